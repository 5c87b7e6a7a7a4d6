"""One DSPy Signature per reasoning step. The docstring is the instruction the model sees.

Atoms and actions are strings in PDDL form, ``(on b1 b2)``, ``(pickup b1)``; a state is a list of atoms.
Fields typed ``list[str]`` / ``str`` here are retyped per task by `signatures.constrain` to Literals over
the domain's vocabulary, so constrained decoding can only produce well-formed answers.
"""

from __future__ import annotations

import dspy

from signatures.types import PlannedStep

__all__ = [
    "Translate",
    "PlanNext",
    "ReplanNext",
    "PlanWhole",
    "ReplanWhole",
    "VerifyState",
    "InvertAction",
    "DiffStates",
    "Verdict",
    "CheckGoal",
    "InverseValidate",
    "StandardValidate",
    "SIGNATURES",
]


class Translate(dspy.Signature):
    """Translate the task, written in natural language, into PDDL: the initial state and the goal.

    Write every fact of the initial state as an atom such as (on b1 b2) and every goal condition as an
    atom, or as (not atom) for something that must not hold at the end. Use only the listed predicates
    and objects."""

    task: str = dspy.InputField(desc="the task in natural language")
    domain: str = dspy.InputField(desc="the predicates and actions of the domain")
    feedback: str = dspy.InputField(desc="what was wrong with an earlier translation; empty at first")
    init: list[str] = dspy.OutputField(desc="the initial state: every atom that holds at the start")
    goal: list[str] = dspy.OutputField(desc="the goal conditions")


class PlanNext(dspy.Signature):
    """You are a robot task planner. Given the current state and the goal, choose the next action and
    write the state it leads to. The resulting state is the current state with the action's delete
    effects removed and its add effects added. Answer (done) when the current state satisfies the goal."""

    domain: str = dspy.InputField(desc="the actions with their preconditions and effects")
    goal: list[str] = dspy.InputField(desc="the goal conditions")
    current_state: list[str] = dspy.InputField(desc="the atoms that hold now")
    previous_actions: list[str] = dspy.InputField(desc="the actions already taken, in order")
    action: str = dspy.OutputField(desc="the next action, or (done)")
    next_state: list[str] = dspy.OutputField(desc="every atom that holds after the action")


class ReplanNext(PlanNext):
    """You are a robot task planner correcting an earlier plan. Given the current state, the goal and
    the feedback on the earlier plan, choose the next action and write the state it leads to. Avoid the
    error the feedback describes. Answer (done) when the current state satisfies the goal."""

    feedback: str = dspy.InputField(desc="why the earlier plan was wrong")


class PlanWhole(dspy.Signature):
    """You are a robot task planner. Write a plan from the initial state to the goal: each step is an
    action and the state it leads to (the previous state minus the action's delete effects plus its
    add effects)."""

    domain: str = dspy.InputField(desc="the actions with their preconditions and effects")
    goal: list[str] = dspy.InputField(desc="the goal conditions")
    current_state: list[str] = dspy.InputField(desc="the atoms that hold now")
    previous_actions: list[str] = dspy.InputField(desc="the actions already taken, in order")
    plan: list[PlannedStep] = dspy.OutputField(desc="the steps, each an action with the state it reaches")


class ReplanWhole(PlanWhole):
    """You are a robot task planner correcting an earlier plan. Write a new plan from the current
    state to the goal that avoids the error the feedback describes; each step is an action and the
    state it leads to."""

    feedback: str = dspy.InputField(desc="why the earlier plan was wrong")


class VerifyState(dspy.Signature):
    """Check one step of a plan. Apply the action to the current state: remove its delete effects and
    add its add effects. Write the resulting state and say whether the claimed state is correct."""

    domain: str = dspy.InputField(desc="the actions with their preconditions and effects")
    current_state: list[str] = dspy.InputField(desc="the state before the action")
    action: str = dspy.InputField(desc="the action of this step")
    claimed_state: list[str] = dspy.InputField(desc="the state the planner says the action reaches")
    resulting_state: list[str] = dspy.OutputField(desc="the state the action really reaches")
    state_correct: bool = dspy.OutputField(desc="true if the claimed state equals the resulting state")


class InvertAction(dspy.Signature):
    """Write the inverse of the action, the action that undoes it, and apply the inverse to the
    resulting state. If the step was feasible, the inverted state equals the state before the action."""

    inverses: str = dspy.InputField(desc="which action undoes which")
    action: str = dspy.InputField(desc="the action of this step")
    resulting_state: list[str] = dspy.InputField(desc="the state after the action")
    inverse_action: str = dspy.OutputField(desc="the action that undoes the action")
    inverted_state: list[str] = dspy.OutputField(desc="the resulting state after applying the inverse action")


class DiffStates(dspy.Signature):
    """Compare two states. List every atom that is in one state but not in the other."""

    current_state: list[str] = dspy.InputField(desc="the state before the action")
    inverted_state: list[str] = dspy.InputField(desc="the state after the action and its inverse")
    difference: list[str] = dspy.OutputField(desc="atoms in exactly one of the two states; empty if equal")


class Verdict(dspy.Signature):
    """Decide whether the action is feasible in the current state. An action is feasible when its
    preconditions hold, so that undoing it returns exactly to the current state: the difference is empty
    and the state is correct. If it is not feasible, say why, naming the atoms of the difference."""

    current_state: list[str] = dspy.InputField(desc="the state before the action")
    action: str = dspy.InputField(desc="the action of this step")
    state_correct: bool = dspy.InputField(desc="whether the claimed resulting state was correct")
    difference: list[str] = dspy.InputField(desc="atoms that differ between the inverted and the current state")
    feasible: bool = dspy.OutputField(desc="true if the action is feasible")
    reason: str = dspy.OutputField(desc="one sentence: why the action is wrong, or 'ok'")


class CheckGoal(dspy.Signature):
    """Check whether the final state of the plan satisfies every goal condition: each goal atom holds
    in the state, and for (not atom) the atom does not hold. If not, name a condition that fails."""

    goal: list[str] = dspy.InputField(desc="the goal conditions")
    final_state: list[str] = dspy.InputField(desc="the state at the end of the plan")
    goal_reached: bool = dspy.OutputField(desc="true if every goal condition holds")
    reason: str = dspy.OutputField(desc="one sentence: which condition fails, or 'ok'")


class InverseValidate(dspy.Signature):
    """Check one step of a plan by inverse reasoning, in order: (1) apply the action to the current
    state and write the resulting state; (2) write the inverse action that undoes it and apply it to the
    resulting state; (3) list the atoms in which the inverted state and the current state differ; (4) the
    action is feasible only if the difference is empty. If not, say why, naming the difference."""

    domain: str = dspy.InputField(desc="the actions with their preconditions and effects")
    inverses: str = dspy.InputField(desc="which action undoes which")
    current_state: list[str] = dspy.InputField(desc="the state before the action")
    action: str = dspy.InputField(desc="the action of this step")
    claimed_state: list[str] = dspy.InputField(desc="the state the planner says the action reaches")
    resulting_state: list[str] = dspy.OutputField(desc="the state the action really reaches")
    state_correct: bool = dspy.OutputField(desc="true if the claimed state equals the resulting state")
    inverse_action: str = dspy.OutputField(desc="the action that undoes the action")
    inverted_state: list[str] = dspy.OutputField(desc="the resulting state after applying the inverse action")
    difference: list[str] = dspy.OutputField(desc="atoms in exactly one of inverted and current state")
    feasible: bool = dspy.OutputField(desc="true if the action is feasible")
    reason: str = dspy.OutputField(desc="one sentence: why the action is wrong, or 'ok'")


class StandardValidate(dspy.Signature):
    """Check one step of a plan. Write the state the action leads to from the current state, then say
    whether the action is feasible (its preconditions hold in the current state) and, if not, why."""

    domain: str = dspy.InputField(desc="the actions with their preconditions and effects")
    current_state: list[str] = dspy.InputField(desc="the state before the action")
    action: str = dspy.InputField(desc="the action of this step")
    resulting_state: list[str] = dspy.OutputField(desc="the state after the action")
    feasible: bool = dspy.OutputField(desc="true if the action is feasible")
    reason: str = dspy.OutputField(desc="one sentence: why the action is wrong, or 'ok'")


# The step names used in method configs and demos files.
SIGNATURES: dict[str, type[dspy.Signature]] = {
    "translate": Translate,
    "plan_next": PlanNext,
    "replan_next": ReplanNext,
    "plan_whole": PlanWhole,
    "replan_whole": ReplanWhole,
    "verify_state": VerifyState,
    "invert_action": InvertAction,
    "diff_states": DiffStates,
    "verdict": Verdict,
    "check_goal": CheckGoal,
    "inverse_validate": InverseValidate,
    "standard_validate": StandardValidate,
}
