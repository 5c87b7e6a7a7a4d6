"""A DSPy Module per reasoning step: a thin wrapper around one Predict over one signature.

At call time the signature is retyped for the task (`signatures.constrained`), the temperature comes
from the schedule, and every LM call is tagged with the step name in the transcript. An answer that does
not parse raises `StepFailure` carrying the reason; the loop turns it into a failed step and feedback.
"""

from __future__ import annotations

from typing import Any, ClassVar

import dspy
import pydantic
from dspy.utils.exceptions import AdapterParseError

from ip_runtime.lm import transcript_context
from pipelines.programs import load_program
from signatures import SIGNATURES, Vocabulary, constrained

__all__ = [
    "StepFailure",
    "TypedStep",
    "Translator",
    "NextActionPlanner",
    "NextActionReplanner",
    "WholePlanner",
    "WholeReplanner",
    "StateVerifier",
    "ActionInverter",
    "StateDiffer",
    "VerdictStep",
    "GoalChecker",
    "FusedInverseValidator",
    "StandardValidator",
    "STEP_MODULES",
]


class StepFailure(Exception):
    """A model answer that could not be used; `reason` is short enough to be feedback."""

    def __init__(self, step: str, reason: str) -> None:
        super().__init__(f"{step}: {reason}")
        self.step = step
        self.reason = reason


def _reason(exc: Exception) -> str:
    text = getattr(exc, "message", None) or str(exc)
    first = " ".join(str(text).split())
    return first[:300]


class TypedStep(dspy.Module):
    """One step: ``forward(vocab=..., temperature=..., **inputs) -> dspy.Prediction``."""

    step: ClassVar[str]

    def __init__(self, demos: list[dspy.Example] | None = None, max_tokens: int | None = None,
                 program: str | None = None) -> None:
        super().__init__()
        self.predict = dspy.Predict(SIGNATURES[self.step])
        self.predict.demos = list(demos or [])
        self.max_tokens = max_tokens
        if program:  # a saved, optimised program (ip-optimize): its demos and instruction replace the defaults
            load_program(self, program)

    def forward(self, *, vocab: Vocabulary | None, temperature: float, **inputs: Any) -> dspy.Prediction:
        base = SIGNATURES[self.step]
        signature = constrained(base, vocab) if vocab is not None else self.predict.signature
        if vocab is not None and self.predict.signature.instructions != base.instructions:
            signature = signature.with_instructions(self.predict.signature.instructions)  # an optimised one
        config: dict[str, Any] = {"temperature": temperature}
        if self.max_tokens:
            config["max_tokens"] = self.max_tokens
        with transcript_context(step=self.step):
            try:
                return self.predict(signature=signature, config=config, **inputs)
            except (AdapterParseError, pydantic.ValidationError, ValueError, TypeError, KeyError) as exc:
                raise StepFailure(self.step, f"the answer could not be read ({_reason(exc)})") from exc


class Translator(TypedStep):
    step = "translate"


class NextActionPlanner(TypedStep):
    step = "plan_next"


class NextActionReplanner(TypedStep):
    step = "replan_next"


class WholePlanner(TypedStep):
    step = "plan_whole"


class WholeReplanner(TypedStep):
    step = "replan_whole"


class StateVerifier(TypedStep):
    step = "verify_state"


class ActionInverter(TypedStep):
    step = "invert_action"


class StateDiffer(TypedStep):
    step = "diff_states"


class VerdictStep(TypedStep):
    step = "verdict"


class GoalChecker(TypedStep):
    step = "check_goal"


class FusedInverseValidator(TypedStep):
    step = "inverse_validate"


class StandardValidator(TypedStep):
    step = "standard_validate"


STEP_MODULES: dict[str, type[TypedStep]] = {
    cls.step: cls
    for cls in (
        Translator, NextActionPlanner, NextActionReplanner, WholePlanner, WholeReplanner, StateVerifier,
        ActionInverter, StateDiffer, VerdictStep, GoalChecker, FusedInverseValidator, StandardValidator,
    )
}
