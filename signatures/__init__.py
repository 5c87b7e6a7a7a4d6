"""The reasoning steps as typed DSPy signatures (one per step), and their per-task constrained forms."""

from signatures.constrain import STATE_FIELDS, PlannedStep, constrained
from signatures.steps import (
    SIGNATURES,
    CheckGoal,
    DiffStates,
    InverseValidate,
    InvertAction,
    PlanNext,
    PlanWhole,
    ReplanNext,
    ReplanWhole,
    StandardValidate,
    Translate,
    Verdict,
    VerifyState,
)
from signatures.vocab import DONE, Vocabulary, vocabulary

__all__ = [
    "SIGNATURES",
    "STATE_FIELDS",
    "DONE",
    "CheckGoal",
    "DiffStates",
    "InverseValidate",
    "InvertAction",
    "PlanNext",
    "PlanWhole",
    "PlannedStep",
    "ReplanNext",
    "ReplanWhole",
    "StandardValidate",
    "Translate",
    "Verdict",
    "VerifyState",
    "Vocabulary",
    "constrained",
    "vocabulary",
]
