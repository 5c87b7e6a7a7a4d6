"""The self-correction loop: translate, plan step by step, validate, re-plan with feedback, execute.

One loop serves every method; the method config names the validator and its steps. The loop decides
only from what the model and the validator say and what the runtime observes. The true problem is
handed in for two things only: the runtime it executes on, and the per-step ground truth written into
the record beside the validator's verdict (`applicable`, `claimed_state_correct`), which no decision
reads. (The external validator reads it too when its method says `external_state: truth`, as ISR-LLM's
rule-based validator knows the real problem.)
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

import dspy

from ip_runtime.domains import Domain
from ip_runtime.errors import InputError
from ip_runtime.records import StepRecord
from ip_runtime.runtime import Runtime
from ip_runtime.sim.model import GroundAction, ProblemModel, State, Task, canonical, diff_states
from pipelines.config import MethodConfig, Schedule
from pipelines.demos import Demos
from pipelines.steps import (
    NextActionPlanner,
    NextActionReplanner,
    StepFailure,
    Translator,
    WholePlanner,
    WholeReplanner,
)
from pipelines.validators import StepInput, Validator, build_validator
from signatures import DONE, Vocabulary

__all__ = ["LoopSettings", "LoopResult", "SelfCorrectionLoop", "describe_domain"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LoopSettings:
    max_refinements: int = 10
    max_steps: int = 15  # actions per plan; bounds a looping model
    translate: bool = True
    translation_attempts: int = 3
    execute: bool = True
    max_tokens: int | None = None  # per call; None: the LM's default


@dataclass
class LoopResult:
    plan: list[str] = field(default_factory=list)
    attempts: int = 0
    steps: list[StepRecord] = field(default_factory=list)
    validator_accepted: bool | None = None
    goal_check: bool | None = None
    translation_ok: bool | None = None
    translation: dict[str, Any] | None = None
    execution_replans: int = 0
    error: str | None = None


@dataclass
class _Outcome:
    accepted: bool
    steps: list[tuple[GroundAction, State]]  # the steps the validator accepted, in order
    proposed: list[GroundAction]  # every action this attempt proposed (accepted ones, then a rejected one)
    feedback: str = ""


def describe_domain(domain: Domain) -> str:
    """The actions with preconditions and effects, one line each, for prompts."""
    lines = []
    for s in domain.model.schemas.values():
        head = "(" + " ".join([s.name, *(v for v, _ in s.params)]) + ")"

        def lits(items, neg=False):
            return " ".join(f"(not ({p} {' '.join(t)}))" if neg else f"({' '.join((p, *t))})" for p, t in items)

        needs = " ".join(x for x in (lits(s.pre_pos), lits(s.pre_neg, neg=True)) if x)
        lines.append(f"{head}: needs {needs or 'nothing'}; adds {lits(s.add) or 'nothing'}; "
                     f"deletes {lits(s.delete) or 'nothing'}")
    return "\n".join(lines)


def describe_vocabulary(domain: Domain, vocab: Vocabulary) -> str:
    preds = " ".join("(" + " ".join([p, *(f"?{t}" for t in types)]) + ")" for p, types in domain.model.predicates.items())
    by_type: dict[str, list[str]] = {}
    for o, t in vocab.objects.items():
        by_type.setdefault(t, []).append(o)
    objs = "; ".join(f"{t}: {' '.join(sorted(os))}" for t, os in by_type.items())
    return f"Predicates: {preds}\nObjects: {objs}"


def _simulate(task: Task, actions: list[GroundAction]) -> State | None:
    state = task.init
    for a in actions:
        if not a.applicable(state):
            return None
        state = a.apply(state)
    return state


class SelfCorrectionLoop(dspy.Module):
    """The episode's reasoning program for one domain and size; `run` plays one problem."""

    def __init__(
        self,
        domain: Domain,
        vocab: Vocabulary,
        method: MethodConfig,
        schedule: Schedule,
        settings: LoopSettings,
        demos: Demos,
    ) -> None:
        super().__init__()
        self.domain = domain
        self.vocab = vocab
        self.method = method
        self.schedule = schedule
        self.settings = settings
        self.demos = demos
        self.domain_text = describe_domain(domain)
        self.vocab_text = describe_vocabulary(domain, vocab)
        mt = settings.max_tokens
        prog = method.programs.get
        self.translator = Translator(demos.get("translate"), mt, prog("translate"))
        if method.plan_mode == "stepwise":
            self.planner = NextActionPlanner(demos.get("plan_next"), mt, prog("plan_next"))
            self.replanner = NextActionReplanner(demos.get("replan_next") or demos.get("plan_next"), mt,
                                                 prog("replan_next"))
        else:
            self.planner = WholePlanner(demos.get("plan_whole"), mt, prog("plan_whole"))
            self.replanner = WholeReplanner(demos.get("replan_whole") or demos.get("plan_whole"), mt,
                                            prog("replan_whole"))

    # ------------------------------------------------------------------------------------ translate
    def translate(self, text: str, true_task: Task, res: LoopResult) -> Task | None:
        if not self.settings.translate:
            return true_task
        feedback = ""
        for k in range(self.settings.translation_attempts):
            try:
                p = self.translator(vocab=self.vocab, temperature=self.schedule.translation.at(k), task=text,
                                    domain=self.vocab_text, feedback=feedback)
                task = self._belief_task(list(p.init), list(p.goal), true_task)
            except (StepFailure, InputError) as exc:
                reason = exc.reason if isinstance(exc, StepFailure) else str(exc)
                feedback = f"Translation {k + 1} was rejected: {reason}"
                log.debug("translation attempt %d failed: %s", k + 1, reason)
                res.error = f"translation failed after {k + 1} attempt(s): {reason}"
                continue
            res.error = None
            res.translation = {"init": sorted(task.init), "goal": sorted(task.problem.goal_pos)
                               + [f"(not {a})" for a in sorted(task.problem.goal_neg)], "attempts": k + 1}
            res.translation_ok = (task.init == true_task.init and task.goal_pos == true_task.goal_pos
                                  and task.goal_neg == true_task.goal_neg)
            return task
        res.translation_ok = False
        return None

    def _belief_task(self, init: list[str], goal: list[str], true_task: Task) -> Task:
        init_atoms = list(dict.fromkeys(canonical(a) for a in init))
        pos, neg = [], []
        for g in dict.fromkeys(str(x).strip() for x in goal):
            low = g.lower()
            if low.startswith("(not ") or low.startswith("(not("):
                neg.append(canonical(low[low.index("(", 1):-1]))
            else:
                pos.append(canonical(g))
        if not pos and not neg:
            raise InputError("the goal is empty")
        if not init_atoms:
            raise InputError("the initial state is empty")
        pddl = self.domain.problem_pddl(f"{true_task.problem.name}-translated", self._n(true_task), init_atoms, pos, neg)
        return self.domain.task(ProblemModel.parse(pddl, source="translation"))

    def _n(self, task: Task) -> int:
        for typ, o in self.domain.spec.objects.items():
            if o.count == "n":
                return sum(1 for t in task.problem.objects.values() if t == typ)
        return 0

    # ----------------------------------------------------------------------------------------- run
    def run(self, text: str, true_task: Task, runtime: Runtime | None = None) -> LoopResult:
        res = LoopResult()
        belief = self.translate(text, true_task, res)
        if belief is None:
            return res
        goal = list(belief.problem.goal_pos) + [f"(not {a})" for a in belief.problem.goal_neg]
        validator = build_validator(
            self.domain, self.method, vocab=self.vocab, demos=self.demos,
            temperature=self.schedule.validation.at, goal=goal, domain_text=self.domain_text,
            external_task=true_task if self.method.external_state == "truth" else belief,
            max_tokens=self.settings.max_tokens,
        )
        execute = self.settings.execute and runtime is not None
        if execute:
            runtime.reset(true_task)
        max_attempts = 1 if not self.method.has_validator else 1 + self.settings.max_refinements
        executed: list[GroundAction] = []
        observed: State = belief.init
        prefix: list[tuple[GroundAction, State]] = []
        feedback = ""
        plan: list[GroundAction] = []
        while res.attempts < max_attempts:
            refinement = res.attempts
            res.attempts += 1
            start = prefix[-1][1] if prefix else observed
            base = executed + [a for a, _ in prefix]
            out = self._attempt(res, belief, true_task, validator, goal, start, base, feedback, refinement)
            plan = base + out.proposed
            if not out.accepted:
                res.validator_accepted = False if self.method.has_validator else None
                feedback = out.feedback
                prefix = prefix + out.steps if self.method.replan_from == "prefix" else []
                continue
            res.validator_accepted = True if self.method.has_validator else None
            if not execute:
                break
            to_run = prefix + out.steps
            prefix = []
            discrepancy = ""
            for k, (action, claimed) in enumerate(to_run):
                obs = runtime.execute(action)
                if obs.executed and not obs.fault:
                    executed.append(action)
                if not obs.executed or obs.fault or obs.state != claimed:
                    discrepancy = self._execution_feedback(action, claimed, obs)
                    observed = obs.state
                    plan = executed + [a for a, _ in to_run[k + 1:]]
                    break
            if not discrepancy:
                plan = list(executed)
                break
            res.execution_replans += 1
            if not self.method.replan_on_execution or res.attempts >= max_attempts:
                break
            feedback = discrepancy
        res.plan = [str(a) for a in plan]
        return res

    @staticmethod
    def _execution_feedback(action: GroundAction, claimed: State, obs: Any) -> str:
        if not obs.executed:
            return f"Executing {action} failed: its preconditions do not hold in the observed state."
        missing, extra = diff_states(claimed, obs.state)
        text = f"After executing {action} the observed state differs from the planned one"
        if obs.fault:
            text += f" ({obs.fault})"
        parts = []
        if missing:
            parts.append("planned but not observed: " + " ".join(missing))
        if extra:
            parts.append("observed but not planned: " + " ".join(extra))
        return text + (": " + "; ".join(parts) if parts else "") + ". Plan again from the observed state."

    # ------------------------------------------------------------------------------------- attempt
    def _attempt(
        self,
        res: LoopResult,
        belief: Task,
        true_task: Task,
        validator: Validator,
        goal: list[str],
        start: State,
        base: list[GroundAction],
        feedback: str,
        refinement: int,
    ) -> _Outcome:
        temperature = self.schedule.planning.at(refinement)
        planner = self.replanner if feedback else self.planner
        extra = {"feedback": feedback} if feedback else {}
        accepted: list[tuple[GroundAction, State]] = []
        actions = list(base)
        state = start
        whole: list[Any] | None = None
        if self.method.plan_mode == "whole":
            try:
                p = planner(vocab=self.vocab, temperature=temperature, domain=self.domain_text, goal=goal,
                            current_state=sorted(state), previous_actions=[str(a) for a in actions], **extra)
                whole = list(p.plan)
            except StepFailure as exc:
                self._record_failure(res, len(actions), exc.reason)
                return _Outcome(False, [], [], f"The plan could not be read: {exc.reason}.")
        for index in range(len(base), self.settings.max_steps):
            if whole is not None:
                if index - len(base) >= len(whole):
                    break
                item = whole[index - len(base)]
                action_text, claimed_atoms = str(item.action), list(item.state)
            else:
                try:
                    p = planner(vocab=self.vocab, temperature=temperature, domain=self.domain_text, goal=goal,
                                current_state=sorted(state), previous_actions=[str(a) for a in actions], **extra)
                except StepFailure as exc:
                    self._record_failure(res, index, exc.reason)
                    return _Outcome(False, accepted, [a for a, _ in accepted],
                                    f"Step {index + 1}: the planner's answer could not be read: {exc.reason}.")
                action_text, claimed_atoms = str(p.action), list(p.next_state)
            if action_text.strip().lower() == DONE:
                break
            try:
                ga = belief.parse_action(action_text, where=f"step {index + 1}")
                claimed = frozenset(belief.check_atom(a, where=f"step {index + 1} state") for a in claimed_atoms)
            except InputError as exc:
                self._record_failure(res, index, str(exc), action_text)
                return _Outcome(False, accepted, [a for a, _ in accepted], f"Step {index + 1} is not valid: {exc}.")
            verdict = validator.check_step(StepInput(index, state, ga, claimed, actions), refinement)
            res.steps.append(self._step_record(res.attempts, index, ga, claimed, verdict, true_task, actions))
            if verdict.verdict is False:
                return _Outcome(False, accepted, [a for a, _ in accepted] + [ga], verdict.feedback)
            accepted.append((ga, claimed))
            actions.append(ga)
            state = claimed
            if belief.is_goal(state):  # the planner's own claimed state reaches the (translated) goal
                break
        gv = validator.check_goal(state, actions, refinement)
        res.goal_check = gv.verdict
        if gv.verdict is False:
            return _Outcome(False, accepted, [a for a, _ in accepted], gv.feedback)
        return _Outcome(True, accepted, [a for a, _ in accepted])

    def _record_failure(self, res: LoopResult, index: int, reason: str, action: str = "") -> None:
        res.steps.append(StepRecord(attempt=res.attempts, index=index, action=action, verdict=None,
                                    parse_error=reason, feedback=reason))

    @staticmethod
    def _step_record(attempt: int, index: int, ga: GroundAction, claimed: State, verdict: Any, true_task: Task,
                     actions_before: list[GroundAction]) -> StepRecord:
        before = _simulate(true_task, actions_before)
        applicable = correct = true_next = None
        unsatisfied: list[str] = []
        if before is not None:
            applicable = ga.applicable(before)
            unsatisfied = ga.unsatisfied(before)
            if applicable:
                true_next = ga.apply(before)
                correct = claimed == true_next
            else:
                correct = False
        f = verdict.fields
        return StepRecord(
            attempt=attempt,
            index=index,
            action=str(ga),
            claimed_state=sorted(claimed),
            verdict=verdict.verdict,
            feedback=verdict.feedback,
            applicable=applicable,
            claimed_state_correct=correct,
            true_state=sorted(true_next) if true_next is not None else None,
            unsatisfied=unsatisfied,
            parse_error=verdict.parse_error,
            inverse_action=f.get("inverse_action"),
            inverted_state=f.get("inverted_state"),
            difference=f.get("difference"),
            validator_state=f.get("resulting_state"),
            validator_state_correct=f.get("state_correct"),
            reason=f.get("reason"),
        )
