"""Action schemas (lifted) and ground actions: the representation `inverse`, `planner` and the
validators build on, and the semantics of applying an action (see `ip_runtime.sim.model` for the whole
description).

A schema grounds against a `Grounding` (a `Task` is one): the objects quantifiers range over, the static
facts, the action costs and the derived predicates. The schema does not know the task's class, so this
module sits below `ip_runtime.sim.task`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from itertools import product
from typing import Any, Protocol, Sequence

from ip_runtime.core.errors import InputError
from ip_runtime.sim import logic
from ip_runtime.sim.atoms import Atom, State, atom

__all__ = ["Literal_", "LiftedEffect", "Schema", "GroundAction", "Grounding"]


class Grounding(Protocol):
    """What grounding a schema needs from its task (`ip_runtime.sim.task.Task` provides it)."""

    axioms: Any  # the ground derived predicates (`Axioms`), or None

    def objects_of(self, typ: str) -> Sequence[str]: ...  # the objects of a type, constants included

    def fixed(self, a: Atom) -> bool | None: ...  # an atom's truth where no action changes it, else None

    def cost_of(self, cost: Any, binding: dict[str, str]) -> Any: ...  # an action cost's value


# --------------------------------------------------------------------------------------------- schemas
Literal_ = tuple[str, tuple[str, ...]]  # (predicate, terms); a term is "?var" or a constant name


@dataclass(frozen=True)
class LiftedEffect:
    """A ``forall``/``when`` effect, flattened: for every binding of ``variables`` (over typed objects),
    when ``condition`` (a lifted formula, None: always) holds before the action, ``delete`` and ``add``."""

    variables: tuple[tuple[str, str], ...] = ()
    condition: Any = None
    add: tuple[Literal_, ...] = ()
    delete: tuple[Literal_, ...] = ()


@dataclass(frozen=True)
class Schema:
    """An action schema: parameters with types, literals over ``?var`` terms and constants (see the
    module docstring for ``eq``, ``pre_rest``, ``effects`` and ``cost``)."""

    name: str
    params: tuple[tuple[str, str], ...]  # (?var, type)
    pre_pos: tuple[Literal_, ...] = ()
    pre_neg: tuple[Literal_, ...] = ()
    add: tuple[Literal_, ...] = ()
    delete: tuple[Literal_, ...] = ()
    virtual: bool = False  # exists only in the validator's reasoning (e.g. cooking's inverse of add)
    eq: tuple[tuple[bool, str, str], ...] = ()  # (positive, t1, t2): top-level (= t1 t2) / (not (= t1 t2))
    pre_rest: Any = None  # the non-literal conjuncts of the precondition, one lifted formula
    effects: tuple[LiftedEffect, ...] = ()  # universal and conditional effects
    cost: Any = None  # None, a number, or ("fn", name, terms): (increase (total-cost) (f ?x))

    @property
    def arity(self) -> int:
        return len(self.params)

    @property
    def is_strips(self) -> bool:
        return not self.eq and self.pre_rest is None and not self.effects

    def signature(self) -> str:
        return "(" + " ".join([self.name, *(f"{v} - {t}" for v, t in self.params)]) + ")"

    def ground(self, args: Sequence[str], task: "Grounding | None" = None, prune: bool = False) -> "GroundAction":
        """The ground action for ``args``. ``task`` gives the objects quantifiers range over, the numeric
        values of action costs and the derived predicates; a STRIPS schema needs none of it. With
        ``prune``, None when the precondition is false on static facts alone (it can never apply)."""
        binding = {v: a for (v, _), a in zip(self.params, args)}

        def inst(lits: tuple[Literal_, ...], b=binding) -> frozenset[Atom]:
            return frozenset(atom(p, *(b.get(t, t) for t in terms)) for p, terms in lits)

        axioms = task.axioms if task is not None else None
        cost = None
        if self.cost is not None:
            cost = task.cost_of(self.cost, binding) if task is not None else (
                self.cost if isinstance(self.cost, (int, float)) else None)
        if self.is_strips:
            return GroundAction(self.name, tuple(args), inst(self.pre_pos), inst(self.pre_neg), inst(self.add),
                                inst(self.delete), cost=cost, axioms=axioms)
        if task is None:
            raise InputError(f"action {self.name}: its quantifiers or conditions need a problem to ground in")
        objects_of = task.objects_of
        parts = []
        for positive, t1, t2 in self.eq:
            a, b = binding.get(t1, t1), binding.get(t2, t2)
            if (a == b) != positive:  # a violated (in)equality stays, for the message; a true one is dropped
                parts.append(("=", a, b) if positive else ("not", ("=", a, b)))
        fixed = task.fixed
        if self.pre_rest is not None:
            g = logic.ground(self.pre_rest, binding, objects_of, fixed)  # static atoms decided
            if g is False:  # never applicable: the full formula, so the message can say what is false
                if prune:
                    return None  # type: ignore[return-value]
                g = logic.ground(self.pre_rest, binding, objects_of)
            if g is not True:
                parts += list(g[1]) if g[0] == "and" else [g]
        pre = None if not parts else parts[0] if len(parts) == 1 else ("and", tuple(parts))
        add, delete = set(inst(self.add)), set(inst(self.delete))
        cond: list[tuple[Any, frozenset[Atom], frozenset[Atom]]] = []
        for e in self.effects:
            pools = [objects_of(t) for _, t in e.variables]
            for combo in product(*pools):
                b = dict(binding)
                b.update({v: o for (v, _), o in zip(e.variables, combo)})
                c = True if e.condition is None else logic.ground(e.condition, b, objects_of, fixed)
                if c is False:
                    continue
                ea, ed = inst(e.add, b), inst(e.delete, b)
                if c is True:
                    add |= ea
                    delete |= ed
                elif ea or ed:
                    cond.append((c, ea, ed))
        return GroundAction(self.name, tuple(args), inst(self.pre_pos), inst(self.pre_neg), frozenset(add),
                            frozenset(delete), pre=pre, cond_effects=tuple(cond), cost=cost, axioms=axioms)


@dataclass(frozen=True)
class GroundAction:
    """A ground action; see the module docstring for the fields and their semantics."""

    name: str
    args: tuple[str, ...]
    pre_pos: frozenset[Atom] = field(default_factory=frozenset)
    pre_neg: frozenset[Atom] = field(default_factory=frozenset)
    add: frozenset[Atom] = field(default_factory=frozenset)
    delete: frozenset[Atom] = field(default_factory=frozenset)
    pre: Any = None  # a ground formula (logic.Cond) beyond the literals, or None
    cond_effects: tuple[tuple[Any, frozenset[Atom], frozenset[Atom]], ...] = ()
    cost: Any = None  # the action cost (int or float); None: the domain has no action costs
    axioms: Any = field(default=None, compare=False, hash=False, repr=False)  # the task's derived predicates

    def __str__(self) -> str:
        return atom(self.name, *self.args)

    @property
    def is_strips(self) -> bool:
        return self.pre is None and not self.cond_effects

    @property
    def effects(self) -> tuple[tuple[Any, frozenset[Atom], frozenset[Atom]], ...]:
        """``(condition, add, delete)`` per effect, the unconditional one first (its condition None)."""
        return ((None, self.add, self.delete), *self.cond_effects)

    def failures(self, state: State) -> list["logic.Failure"]:
        """What the state violates, part by part (`logic.Failure`): missing atoms, present negative
        ones, then the parts of ``pre`` that are false."""
        out = [logic.Failure("missing", a, a) for a in sorted(self.pre_pos - state)]
        out += [logic.Failure("present", f"(not {a})", a) for a in sorted(self.pre_neg & state)]
        if self.pre is not None:
            out += logic.failures(self.pre, state)
        return out

    def unsatisfied(self, state: State) -> list[str]:
        """Every precondition the state violates: atoms, a violated negative one as ``(not (p x))``, and
        for the other parts the text of `logic.Failure` (the disjunction none of whose branches holds, the
        false ``forall`` instance with its binding, the ``exists`` without a witness, ``(not (= a a))``)."""
        missing = sorted(self.pre_pos - state)
        present = sorted(f"(not {a})" for a in self.pre_neg & state)
        if self.pre is None:
            return missing + present
        return missing + present + [f.text for f in logic.failures(self.pre, state)]

    def applicable(self, state: State) -> bool:
        return self.pre_pos <= state and not (self.pre_neg & state) and (
            self.pre is None or logic.holds(self.pre, state))

    def triggered(self, state: State) -> list[int]:
        """Indexes into ``cond_effects`` of the conditional effects whose condition holds in ``state``."""
        return [i for i, (c, _, _) in enumerate(self.cond_effects) if logic.holds(c, state)]

    def apply(self, state: State) -> State:
        """Effect conditions in ``state``, then all deletes, then all adds, then the derived predicates;
        preconditions are not checked here."""
        if self.cond_effects:
            add, delete = set(self.add), set(self.delete)
            for c, a, d in self.cond_effects:
                if logic.holds(c, state):
                    add |= a
                    delete |= d
            nxt = (state - delete) | add
        else:
            nxt = (state - self.delete) | self.add
        if self.axioms is not None:
            return self.axioms.closure(nxt)
        return nxt

