"""Pydantic types shared by the signatures. Atoms and actions are PDDL strings: ``(on b1 b2)``."""

from __future__ import annotations

import pydantic

__all__ = ["PlannedStep"]


class PlannedStep(pydantic.BaseModel):
    """One step of a whole plan: the action and the state it claims to reach."""

    action: str
    state: list[str]
