"""Judge one given plan with a method's validator chain, step by step, as an episode would; and label it
with the simulator's truth, apart from the validator.

The validator reads what it reads in an episode (`pipelines.contract.STEP_INPUTS`), built from the true
problem instead of a translation: the state before the step (the true initial state, then the previous
step's claimed state, as the planner's belief), the action, the claimed state, the previous actions, the
true goal, the domain text and the inverse descriptions; a rule-based check simulates the true task. The
claims come from the protocol `verify.claims`:

- ``effects``: the state the action's effects give from the true state before it, applied whether or not
  its preconditions hold (what a planner that ignores preconditions would claim);
- ``true``: the true next state where the action applies; where it does not, the state before it,
  unchanged (an action that cannot run changes nothing);
- ``recorded``: the planner's own claimed states from an ip-run run directory.

After the first inapplicable step there is no true state: the claims then start from the previous claim,
and those steps carry no truth (``applicable`` None), as the episode scorer leaves them.

By default a plan's verdict is its first rejected step and the steps after it are not judged (recorded with
the simulator's truth and no verdict); ``all_steps`` judges every step and the goal. A step the problem
cannot ground (``verify.unreadable=invalid``) ends the plan: invalid there, and rejected there, as an
episode rejects a planner answer it cannot ground before any validator step sees it.
"""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass, field
from typing import Any

from ip_runtime.lm import transcript_context
from ip_runtime.records.episode import StepRecord
from ip_runtime.verify.plans import PlanItem
from pipelines.program import MethodProgram

__all__ = ["Judgement", "judge_plan", "NOT_JUDGED"]

NOT_JUDGED = "not judged: an earlier step was rejected"


@dataclass
class Judgement:
    valid: bool
    goal_reached: bool | None
    accepted: bool
    goal_check: bool | None
    first_invalid_step: int | None
    first_rejected_step: int | None
    steps: list[StepRecord] = field(default_factory=list)


def judge_plan(program: MethodProgram, item: PlanItem, vocab: Any, claims: str, all_steps: bool,
               tag: bool = True) -> Judgement:
    """The validator's and the simulator's verdicts on `item`'s plan. LM and runtime errors propagate.
    `tag`: tag the steps' LM calls for the viewer (False for a chain of computed steps: no call to tag)."""
    def tags(**t: Any) -> Any:
        return transcript_context(**t) if tag else nullcontext()

    task = item.task
    base = program.base_context(task.goal_list(), task)
    true: Any = task.init  # the true state before the step; None once a step failed
    shown = task.init  # the state the validator is shown before the step (the previous claim)
    prev: list[Any] = []
    steps: list[StepRecord] = []
    first_invalid = first_rejected = None
    for k, ga in enumerate(item.actions):
        start = true if true is not None else shown
        if claims == "recorded":
            claimed = item.claims[k]
        elif claims == "true":
            claimed = ga.apply(start) if ga.applicable(start) else start
        else:
            claimed = ga.apply(start)
        unsat: list[str] = []
        applicable = true_next = correct = None
        if true is not None:
            unsat = ga.unsatisfied(true)
            applicable = not unsat
            true_next = ga.apply(true) if applicable else None
            correct = (claimed == true_next) if applicable else False
            if not applicable and first_invalid is None:
                first_invalid = k
        step: dict[str, Any] = dict(attempt=1, index=k, action=str(ga), claimed_state=sorted(claimed),
                                    applicable=applicable, unsatisfied=unsat,
                                    true_state=sorted(true_next) if true_next is not None else None,
                                    claimed_state_correct=correct)
        if all_steps or first_rejected is None:
            with tags(attempt=1, step_index=k):  # one pass, as the viewer shows it
                verdict, fb, fields, perr = program.check_step(base, vocab, k, shown, ga, claimed, prev,
                                                               item.refinement)
            step.update(verdict=verdict, feedback=fb, parse_error=perr, inverse_action=fields.get("inverse_action"),
                        inverted_state=fields.get("inverted_state"), difference=fields.get("difference"),
                        validator_state=fields.get("resulting_state"),
                        validator_state_correct=fields.get("state_correct"), reason=fields.get("reason"))
            if verdict is False and first_rejected is None:
                first_rejected = k
        else:
            step["feedback"] = NOT_JUDGED
        steps.append(StepRecord(**step))
        prev.append(ga)
        shown = claimed
        true = true_next
    if item.unreadable is not None:  # a step the problem cannot ground: invalid there, and rejected there
        k, (text, why) = len(item.actions), item.unreadable
        steps.append(StepRecord(attempt=1, index=k, action=text, verdict=None, parse_error=why,
                                feedback=f"Step {k + 1} is not valid: {why}.",
                                applicable=False if true is not None else None))
        first_invalid = k if first_invalid is None else first_invalid
        first_rejected = k if first_rejected is None else first_rejected
        return Judgement(valid=False, goal_reached=None, accepted=False, goal_check=None,
                         first_invalid_step=first_invalid, first_rejected_step=first_rejected, steps=steps)
    goal_reached = task.is_goal(true) if true is not None else None
    if first_invalid is None and not goal_reached:
        first_invalid = len(item.actions)  # every step applies; the goal does not hold
    goal_check = None
    if all_steps or first_rejected is None:
        with tags(attempt=1):
            goal_check, _ = program.check_goal(base, vocab, shown, prev, item.refinement)
        if goal_check is False and first_rejected is None:
            first_rejected = len(item.actions)
    return Judgement(valid=first_invalid is None, goal_reached=goal_reached,
                     accepted=first_rejected is None, goal_check=goal_check,
                     first_invalid_step=first_invalid, first_rejected_step=first_rejected, steps=steps)
