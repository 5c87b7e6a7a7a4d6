"""The vocabulary of one domain at one size: every ground atom and action, as Literal types.

Typing an output field with a Literal over the task's atoms or actions lets constrained decoding (the
embedded engine turns the JSON schema into a grammar) produce only well-formed, type-correct answers.
A hosted model gets the same enum in its schema; an answer outside it fails to parse and is handled as a
failed step.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from itertools import product
from typing import Any, Literal

from ip_runtime.domains import Domain
from ip_runtime.sim.model import atom

__all__ = ["Vocabulary", "vocabulary", "DONE"]

DONE = "(done)"  # the planner's answer when it believes the goal is reached


@dataclass(frozen=True, eq=False)  # identity hash: one instance per (domain, n), see vocabulary()
class Vocabulary:
    objects: dict[str, str]  # object -> type, constants included
    atoms: tuple[str, ...]  # every ground atom
    actions: tuple[str, ...]  # every ground plan action (no virtual ones)
    inverse_actions: tuple[str, ...]  # every ground action the validator may use to undo (virtual included)

    @functools.cached_property
    def atom_type(self) -> Any:
        return Literal[self.atoms]  # type: ignore[valid-type]

    @functools.cached_property
    def goal_type(self) -> Any:
        """A goal literal: an atom, or a negated atom ``(not (p x))``."""
        return Literal[self.atoms + tuple(f"(not {a})" for a in self.atoms)]  # type: ignore[valid-type]

    @functools.cached_property
    def action_type(self) -> Any:
        return Literal[self.actions]  # type: ignore[valid-type]

    @functools.cached_property
    def next_action_type(self) -> Any:
        return Literal[self.actions + (DONE,)]  # type: ignore[valid-type]

    @functools.cached_property
    def inverse_action_type(self) -> Any:
        return Literal[self.inverse_actions]  # type: ignore[valid-type]


@functools.cache
def _vocab(domain: Domain, n: int) -> Vocabulary:
    model = domain.model
    objects = dict(model.constants)
    for typ, names in domain.object_names(n).items():
        objects.update({o: typ for o in names})

    def pool(typ: str) -> list[str]:
        return sorted(o for o, t in objects.items() if model.is_subtype(t, typ))

    atoms = tuple(
        atom(p, *args) for p, types in model.predicates.items() for args in product(*(pool(t) for t in types))
    )

    def ground(schemas) -> tuple[str, ...]:
        return tuple(
            atom(s.name, *args) for s in schemas for args in product(*(pool(t) for _, t in s.params))
        )

    actions = ground(model.schemas.values())
    targets = {domain.inverse_schema(a).name: domain.inverse_schema(a) for a in domain.spec.inverse}
    inverse = ground(targets[name] for name in sorted(targets))
    return Vocabulary(objects, atoms, actions, inverse)


def vocabulary(domain: Domain, n: int) -> Vocabulary:
    """The vocabulary of `domain` with `n` objects of each sized type (cached)."""
    return _vocab(domain, n)
