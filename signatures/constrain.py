"""Derive a task-specific signature whose output fields are constrained to the domain's vocabulary.

Signatures are derived, never mutated: `constrained(PlanNext, vocab)` returns a new class. Only output
fields are retyped (inputs are data we write); the field names carry the kind of value they hold.
"""

from __future__ import annotations

import functools
from typing import Any

import dspy
import pydantic

from signatures.types import PlannedStep
from signatures.vocab import Vocabulary

__all__ = ["PlannedStep", "constrained", "STATE_FIELDS"]

# Output fields holding a state (a list of atoms).
STATE_FIELDS = ("init", "next_state", "resulting_state", "inverted_state")


@functools.cache
def _planned_step_type(vocab: Vocabulary) -> type[pydantic.BaseModel]:
    return pydantic.create_model(
        "PlannedStep",
        __base__=PlannedStep,
        action=(vocab.action_type, ...),
        state=(vocab.state_type, ...),
    )


def _field_type(name: str, vocab: Vocabulary) -> Any | None:
    if name in STATE_FIELDS:
        return vocab.state_type
    if name == "difference":
        return vocab.difference_type
    if name == "goal":
        return vocab.goal_list_type
    if name == "action":
        return vocab.next_action_type
    if name == "inverse_action":
        return vocab.inverse_action_type
    if name == "plan":
        return list[_planned_step_type(vocab)]
    return None


@functools.cache
def constrained(signature: type[dspy.Signature], vocab: Vocabulary) -> type[dspy.Signature]:
    """`signature` with its state, goal and action outputs typed as patterns over `vocab`."""
    out = signature
    for name in signature.output_fields:
        typ = _field_type(name, vocab)
        if typ is not None:
            out = out.with_updated_fields(name, type_=typ)
    return out
