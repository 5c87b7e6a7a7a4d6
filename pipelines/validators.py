"""The four validators behind one interface: check a step, check the goal.

- `none`: no checks (no_validator).
- `external`: the rule-based validator (`ip_runtime.external_validator`): precondition checks with fixed
  messages per error type, simulating the plan's actions (never trusting the model's claimed states).
- `standard`: the model judges each step in one answer (self-correction without IP).
- `inverse`: the model runs the inverse-prompting steps named by the method config, in order.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

from ip_runtime import external_validator
from ip_runtime.domains import Domain
from ip_runtime.sim.model import GroundAction, State, Task, diff_states
from pipelines.config import MethodConfig
from pipelines.demos import Demos
from pipelines.steps import STEP_MODULES, StepFailure, TypedStep
from signatures import Vocabulary

__all__ = ["StepInput", "StepVerdict", "GoalVerdict", "Validator", "build_validator"]


@dataclass
class StepInput:
    index: int  # 0-based position in the plan
    state_before: State  # the plan's state before the step (the model's belief)
    action: GroundAction
    claimed_state: State  # the state the planner says the step reaches
    actions_before: list[GroundAction]  # every action before this one, from the episode's start


@dataclass
class StepVerdict:
    verdict: bool | None  # None: nothing was checked
    feedback: str = ""
    fields: dict[str, Any] = field(default_factory=dict)  # the validator's typed answers
    parse_error: str = ""


@dataclass
class GoalVerdict:
    verdict: bool | None
    feedback: str = ""
    parse_error: str = ""


def _sorted(atoms: Any) -> list[str]:
    return sorted(set(atoms or []))


class Validator:
    """Base: accepts everything without checking (the no_validator method)."""

    kind = "none"

    def check_step(self, step: StepInput, refinement: int) -> StepVerdict:
        return StepVerdict(None)

    def check_goal(self, state: State, actions: list[GroundAction], refinement: int) -> GoalVerdict:
        return GoalVerdict(None)


class ExternalValidator(Validator):
    """Rule-based: simulate the plan's actions from its base task's initial state."""

    kind = "external"

    def __init__(self, domain: Domain, task: Task, method: MethodConfig) -> None:
        self.domain = domain
        self.task = task
        self.method = method

    def _state(self, actions: list[GroundAction]) -> State | None:
        state = self.task.init
        for a in actions:
            if not a.applicable(state):
                return None
            state = a.apply(state)
        return state

    def check_step(self, step: StepInput, refinement: int) -> StepVerdict:
        if "check_preconditions" not in self.method.steps:
            return StepVerdict(None)
        state = self._state(step.actions_before)
        if state is None:  # cannot happen: an earlier failing step stops the plan
            return StepVerdict(False, f"Step {step.index + 1} follows a failed step.")
        if step.action.applicable(state):
            return StepVerdict(True)
        return StepVerdict(False, external_validator.step_feedback(self.domain, self.task, state, step.action, step.index))

    def check_goal(self, state: State, actions: list[GroundAction], refinement: int) -> GoalVerdict:
        if not self.method.checks_goal:
            return GoalVerdict(None)
        real = self._state(actions)
        if real is None:
            return GoalVerdict(False, "The plan has a step whose preconditions do not hold.")
        if self.task.is_goal(real):
            return GoalVerdict(True)
        return GoalVerdict(False, external_validator.goal_feedback(self.domain, self.task, real))


class ModelValidator(Validator):
    """The LLM validates: the method's steps, in the order the config lists them."""

    def __init__(
        self,
        domain: Domain,
        vocab: Vocabulary,
        method: MethodConfig,
        demos: Demos,
        temperature: Callable[[int], float],
        goal: list[str],
        domain_text: str,
        max_tokens: int | None = None,
    ) -> None:
        self.kind = method.validator
        self.domain = domain
        self.vocab = vocab
        self.method = method
        self.temperature = temperature
        self.goal = goal
        self.domain_text = domain_text
        self.inverses = "\n".join(domain.inverse_descriptions())
        names = set(method.steps)
        self.modules: dict[str, TypedStep] = {
            name: STEP_MODULES[name](demos.get(name), max_tokens=max_tokens, program=method.programs.get(name))
            for name in names
        }

    def _call(self, name: str, refinement: int, **inputs: Any) -> Any:
        return self.modules[name](vocab=self.vocab, temperature=self.temperature(refinement), **inputs)

    # ---- one step
    def check_step(self, step: StepInput, refinement: int) -> StepVerdict:
        ctx: dict[str, Any] = {}
        before = sorted(step.state_before)
        claimed = sorted(step.claimed_state)
        action = str(step.action)
        try:
            for name in self.method.step_steps:
                if name == "standard_validate":
                    p = self._call(name, refinement, domain=self.domain_text, current_state=before, action=action)
                    ctx.update(resulting_state=_sorted(p.resulting_state), feasible=bool(p.feasible), reason=p.reason)
                elif name == "verify_state":
                    p = self._call(name, refinement, domain=self.domain_text, current_state=before, action=action,
                                   claimed_state=claimed)
                    ctx.update(resulting_state=_sorted(p.resulting_state), state_correct=bool(p.state_correct))
                elif name == "invert_action":
                    p = self._call(name, refinement, inverses=self.inverses, action=action,
                                   resulting_state=ctx.get("resulting_state", claimed))
                    ctx.update(inverse_action=p.inverse_action, inverted_state=_sorted(p.inverted_state))
                elif name == "diff_states":
                    inverted = ctx.get("inverted_state", ctx.get("resulting_state", claimed))
                    if self.method.difference == "computed":
                        ctx["difference"] = _difference(before, inverted)
                    else:
                        p = self._call(name, refinement, current_state=before, inverted_state=inverted)
                        ctx["difference"] = _sorted(p.difference)
                elif name == "verdict":
                    if self.method.verdict == "computed":
                        ctx.update(_computed_verdict(ctx))
                    else:
                        p = self._call(name, refinement, current_state=before, action=action,
                                       state_correct=ctx.get("state_correct", True),
                                       difference=ctx.get("difference", []))
                        ctx.update(feasible=bool(p.feasible), reason=p.reason)
                elif name == "inverse_validate":
                    p = self._call(name, refinement, domain=self.domain_text, inverses=self.inverses,
                                   current_state=before, action=action, claimed_state=claimed)
                    ctx.update(resulting_state=_sorted(p.resulting_state), state_correct=bool(p.state_correct),
                               inverse_action=p.inverse_action, inverted_state=_sorted(p.inverted_state),
                               difference=_sorted(p.difference), feasible=bool(p.feasible), reason=p.reason)
                    if self.method.difference == "computed":
                        ctx["difference"] = _difference(before, ctx["inverted_state"])
                    if self.method.verdict == "computed":
                        ctx.update(_computed_verdict(ctx))
        except StepFailure as exc:
            return StepVerdict(False, f"Step {step.index + 1} {action} could not be checked: {exc.reason}.",
                               ctx, parse_error=str(exc))
        if "feasible" not in ctx:  # no verdict step ran and the verdict is computed
            ctx.update(_computed_verdict(ctx))
        ok = bool(ctx["feasible"])
        return StepVerdict(ok, "" if ok else self._feedback(step, ctx), ctx)

    def _feedback(self, step: StepInput, ctx: dict[str, Any]) -> str:
        action = str(step.action)
        reason = str(ctx.get("reason") or "").strip()
        text = f"Step {step.index + 1} {action} is wrong"
        text += f": {reason.rstrip('.')}." if reason and reason.lower() != "ok" else "."
        diff = ctx.get("difference")
        if diff:
            inverse = ctx.get("inverse_action")
            undo = f"Undoing it with {inverse}" if inverse else "Undoing it"
            text += f" {undo} does not return to the state before it; they differ in {' & '.join(diff)}."
        elif ctx.get("state_correct") is False and ctx.get("resulting_state") is not None:
            text += f" The state after it should be: {' '.join(ctx['resulting_state'])}."
        return text

    # ---- the goal
    def check_goal(self, state: State, actions: list[GroundAction], refinement: int) -> GoalVerdict:
        if not self.method.checks_goal:
            return GoalVerdict(None)
        try:
            p = self._call("check_goal", refinement, goal=self.goal, final_state=sorted(state))
        except StepFailure as exc:
            return GoalVerdict(False, f"The goal could not be checked: {exc.reason}.", parse_error=str(exc))
        if bool(p.goal_reached):
            return GoalVerdict(True)
        reason = str(p.reason or "").strip()
        return GoalVerdict(False, "The plan does not reach the goal" + (f": {reason.rstrip('.')}." if reason else "."))


def _difference(a: list[str], b: list[str]) -> list[str]:
    only_a, only_b = diff_states(a, b)
    return sorted(only_a + only_b)


def _computed_verdict(ctx: dict[str, Any]) -> dict[str, Any]:
    diff = ctx.get("difference") or []
    ok = ctx.get("state_correct", True) is not False and not diff
    if ok:
        return {"feasible": True, "reason": "ok"}
    why = "undoing it does not restore the state before it" if diff else "the claimed state is wrong"
    return {"feasible": False, "reason": why}


def build_validator(
    domain: Domain,
    method: MethodConfig,
    *,
    vocab: Vocabulary,
    demos: Demos,
    temperature: Callable[[int], float],
    goal: list[str],
    domain_text: str,
    external_task: Task,
    max_tokens: int | None = None,
) -> Validator:
    if method.validator == "none":
        return Validator()
    if method.validator == "external":
        return ExternalValidator(domain, external_task, method)
    return ModelValidator(domain, vocab, method, demos, temperature, goal, domain_text, max_tokens)
