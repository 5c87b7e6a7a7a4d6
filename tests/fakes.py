"""Scripted models for offline tests: a DSPy custom engine that answers by step name.

The engine reads the step from the transcript tags (`current_tags()["step"]`, set by every pipeline
step) and the input fields from the last user message, and returns JSON for the JSONAdapter.
`Oracle` answers every step correctly from the simulator; tests wrap it to inject mistakes.
"""

from __future__ import annotations

import json
import re
from typing import Any, Callable

from dspy.lm15 import Message, Response, Usage, response_to_events

from ip_runtime.domains import Domain
from ip_runtime.lm import TranscribedLM, current_tags
from ip_runtime.planning.planner import optimal_plan
from ip_runtime.sim.model import ProblemModel, Task, diff_states

_FIELD = re.compile(r"\[\[ ## (\w+) ## \]\]\n(.*?)(?=\n\n\[\[ ## |\n\nRespond with|\Z)", re.S)

Answer = Callable[[str, dict[str, Any]], dict[str, Any] | str]


def parse_inputs(request: Any) -> dict[str, Any]:
    text = request.messages[-1].text or ""
    out: dict[str, Any] = {}
    for name, value in _FIELD.findall(text):
        value = value.strip()
        if value in ("True", "False"):  # DSPy writes a bool input as Python does
            out[name] = value == "True"
            continue
        try:
            out[name] = json.loads(value)
        except json.JSONDecodeError:
            out[name] = value
    return out


class ScriptedEngine:
    supports_response_schema = True
    supports_function_calling = False
    supports_reasoning = False
    supported_params = frozenset({"max_tokens", "temperature", "response_format", "seed", "stop"})

    def __init__(self, answer: Answer) -> None:
        self.answer = answer
        self.calls: list[tuple[str, dict[str, Any], float | None]] = []

    def complete(self, request: Any) -> Response:
        step = current_tags().get("step", "?")
        inputs = parse_inputs(request)
        self.calls.append((step, inputs, request.config.temperature))
        out = self.answer(step, inputs)
        text = out if isinstance(out, str) else json.dumps(out)
        return Response(id=None, model="scripted", message=Message.assistant(text), finish_reason="stop",
                        usage=Usage(input_tokens=len(str(inputs)) // 4, output_tokens=len(text) // 4))

    def stream(self, request: Any):
        return response_to_events(self.complete(request))

    def close(self) -> None:
        pass


class AsyncScripted:
    def __init__(self, sync: ScriptedEngine) -> None:
        self.sync = sync

    async def complete(self, request: Any) -> Response:
        return self.sync.complete(request)

    async def aclose(self) -> None:
        pass


def scripted_lm(answer: Answer, transcript=None) -> tuple[TranscribedLM, ScriptedEngine]:
    eng = ScriptedEngine(answer)
    lm = TranscribedLM("local/scripted", engine=eng, async_engine=AsyncScripted(eng), transcript=transcript,
                       lm_name="scripted", cache=False, num_retries=0)
    return lm, eng


class Oracle:
    """Correct answers for every step, computed with the simulator (the translation returns the truth)."""

    def __init__(self, domain: Domain, tasks: dict[str, Task]) -> None:
        self.domain = domain
        self.tasks = tasks  # task text -> true task

    def task_for(self, inputs: dict[str, Any]) -> Task:
        return next(iter(self.tasks.values()))

    @property
    def _objects(self) -> dict[str, str]:
        """Every problem's objects (problems of a foreign domain name their own)."""
        out: dict[str, str] = {}
        for t in self.tasks.values():
            out.update(t.problem.objects)
        return out

    def _any_task(self) -> Task:
        """A task over every problem's objects, to ground the actions the validating steps are asked about."""
        if getattr(self, "_union", None) is None:
            base = next(iter(self.tasks.values()))
            pm = ProblemModel(base.problem.name, base.problem.domain_name, self._objects, base.init, (), ())
            self._union = self.domain.task(pm)
        return self._union

    def _state_task(self, state: list[str], goal: list[str]) -> Task:
        base = next(iter(self.tasks.values()))
        pos = [g for g in goal if not g.startswith("(not ")]
        neg = [g[5:-1] for g in goal if g.startswith("(not ")]
        pddl = self.domain.problem_pddl("s", self.domain.size_of(base.problem), list(state), pos, neg,
                                        objects=self._objects)
        return self.domain.task(ProblemModel.parse(pddl))

    def __call__(self, step: str, x: dict[str, Any]) -> dict[str, Any]:
        if step == "translate":
            t = self.tasks.get(x["task"]) or self.task_for(x)
            return {"init": sorted(t.init), "goal": list(t.problem.goal_pos) + [f"(not {a})" for a in t.problem.goal_neg]}
        if step in ("plan_next", "replan_next"):
            t = self._state_task(x["current_state"], x["goal"])
            if t.is_goal(t.init):
                return {"action": "(done)", "next_state": sorted(t.init)}
            a = optimal_plan(t)[0]
            return {"action": str(a), "next_state": sorted(a.apply(t.init))}
        if step in ("plan_whole", "replan_whole"):
            t = self._state_task(x["current_state"], x["goal"])
            s, out = t.init, []
            for a in optimal_plan(t):
                s = a.apply(s)
                out.append({"action": str(a), "state": sorted(s)})
            return {"plan": out}
        t = self._any_task()
        if step in ("verify_state", "standard_validate", "inverse_validate"):
            before = frozenset(x["current_state"])
            a = t.parse_action(x["action"])
            ok = a.applicable(before)
            result = sorted(a.apply(before)) if ok else sorted(before)
            out: dict[str, Any] = {"resulting_state": result}
            if step == "standard_validate":
                return {**out, "feasible": ok, "reason": "ok" if ok else "preconditions do not hold"}
            out["state_correct"] = ok and sorted(x["claimed_state"]) == result
            if step == "verify_state":
                return out
            inv = self.domain.inverse(a, t)
            inverted = sorted(inv.apply(a.apply(before))) if ok else sorted(before | a.add)
            only_a, only_b = diff_states(inverted, before)
            return {**out, "inverse_action": str(inv), "inverted_state": inverted, "difference": only_a + only_b,
                    "feasible": ok and out["state_correct"], "reason": "ok" if ok else "preconditions do not hold"}
        if step == "invert_action":
            a = t.parse_action(x["action"])
            inv = self.domain.inverse(a, t)
            return {"inverse_action": str(inv), "inverted_state": sorted(inv.apply(frozenset(x["resulting_state"])))}
        if step == "diff_states":
            only_a, only_b = diff_states(x["current_state"], x["inverted_state"])
            return {"difference": only_a + only_b}
        if step == "verdict":
            ok = bool(x["state_correct"]) and not x["difference"]
            return {"feasible": ok, "reason": "ok" if ok else "the difference is " + " & ".join(x["difference"])}
        if step == "check_goal":
            g = self._state_task(x["final_state"], x["goal"])
            return {"goal_reached": g.is_goal(g.init), "reason": "ok" if g.is_goal(g.init) else "goal not reached"}
        raise AssertionError(f"unscripted step {step}")
