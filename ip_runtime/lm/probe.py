"""A typed probe signature: a nested pydantic answer with a 40-value Literal field.

Shared by the LM tests and `benchmarks/bench_lm.py` to check that constrained decoding makes every
answer parse (enums and nested models included).
"""

from __future__ import annotations

from typing import Literal

import dspy
import pydantic

__all__ = ["ATOMS", "Fact", "Answer", "PickFact"]

ATOMS = tuple(f"(on b{i} b{j})" for i in range(1, 8) for j in range(1, 8) if i != j)[:40]


class Fact(pydantic.BaseModel):
    atom: Literal[ATOMS]  # type: ignore[valid-type]
    holds: bool


class Answer(pydantic.BaseModel):
    fact: Fact
    action: Literal["pickup", "putdown", "stack", "unstack"]


class PickFact(dspy.Signature):
    """Name one fact that holds in the blocks world state, and the next action towards the goal."""

    state: str = dspy.InputField(desc="the current state")
    answer: Answer = dspy.OutputField(desc="a fact that holds and an action")
