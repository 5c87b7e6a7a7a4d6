"""The inverse-action map derived from the PDDL, checked on sampled reachable states.

For every action A the derivation looks for an action B and an argument mapping (B's i-th parameter takes
A's ``args[i]``-th argument) such that B, applied right after A, is applicable and restores the state,
from every sampled reachable state where A applies and changes something (the same property
`checks.check_inverse_map` tests for a hand-written map). Candidates are enumerated in a fixed order
(actions by name, mappings lexicographically), first pruned by a lifted test on the schemas (B's
preconditions are guaranteed after A, B deletes what A added and adds back what A deleted, and touches
nothing else), then checked on the states; the first survivor wins, so the map is the same in every
process.

An action without an inverse gets a *virtual* one, ``undo-<action>``: its preconditions are A's effects
(the added atoms true, the deleted ones false), its effects their reversal. It exists only in the
validator's reasoning, like the hand-written virtual actions of cooking. A virtual inverse is exact when A
deletes only atoms it requires (true of STRIPS domains as written); it is checked on the same states,
and one that does not restore them is reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product
from typing import Iterable, Mapping, Sequence

from ip_runtime.sim.model import DomainModel, Literal_, Schema, State, Task

__all__ = ["InverseEntry", "derive_inverse_map", "virtual_inverse", "format_inverse_map"]


@dataclass(frozen=True)
class InverseEntry:
    """How one action is undone: ``action`` applied to the original's arguments at ``args``."""

    action: str
    args: tuple[int, ...]
    kind: str  # "given" (domain.yaml), "derived" (a PDDL action), "virtual" (built here)
    checked: int = 0  # applications of the action it was checked on
    exact: bool = True  # restored every sampled state


def _rename(lits: Iterable[Literal_], mapping: Mapping[str, str]) -> frozenset[Literal_]:
    return frozenset((p, tuple(mapping.get(t, t) for t in terms)) for p, terms in lits)


def _static_predicates(model: DomainModel) -> set[str]:
    changed = {p for s in model.schemas.values() for p, _ in (*s.add, *s.delete)}
    return set(model.predicates) - changed


def _lifted_ok(a: Schema, b: Schema, args: Sequence[int], static: set[str] = frozenset()) -> bool:
    """B, its variables renamed to A's through ``args``, can undo A whatever the binding. With ``static``
    predicates given, B may also require atoms of those (true or not, the sampled states decide)."""
    mapping = {v: a.params[i][0] for (v, _), i in zip(b.params, args)}
    a_pre, a_add, a_del = set(a.pre_pos), set(a.add), set(a.delete)
    b_pre, b_neg = _rename(b.pre_pos, mapping), _rename(b.pre_neg, mapping)
    b_add, b_del = _rename(b.add, mapping), _rename(b.delete, mapping)
    after_sure = a_add | (a_pre - a_del)
    if not {lit for lit in b_pre if lit[0] not in static} <= after_sure:
        return False
    if b_neg & after_sure:
        return False
    if not (a_add - a_pre - a_del) <= b_del:  # what A made true must go again
        return False
    if not (a_del & a_pre) - a_add <= b_add:  # what A removed must come back
        return False
    if not b_del <= a_add | a_del:  # nothing else may be deleted
        return False
    return b_add <= a_pre | a_del


def _candidates(model: DomainModel, a: Schema, schemas: Sequence[Schema]) -> list[tuple[Schema, tuple[int, ...], bool]]:
    """(B, args, proven): every candidate passing the lifted test with static preconditions left to the
    states; ``proven`` when it passes without that allowance (it then holds in every state)."""
    static = _static_predicates(model)
    out = []
    for b in schemas:
        pools = []
        for _, tb in b.params:
            pools.append([i for i, (_, ta) in enumerate(a.params) if model.is_subtype(ta, tb)])
        for args in product(*pools):
            if _lifted_ok(a, b, args, static):
                out.append((b, tuple(args), _lifted_ok(a, b, args)))
    return out


def virtual_inverse(model: DomainModel, a: Schema, name: str) -> Schema:
    """``undo-<a>``: preconditions = a's effects (added true, deleted false), effects = their reversal."""
    add, dele, pre = set(a.add), set(a.delete), set(a.pre_pos)
    return Schema(
        name=name,
        params=a.params,
        pre_pos=tuple(sorted(add - dele)),
        pre_neg=tuple(sorted(dele - add)),
        add=tuple(sorted(dele - add)),
        delete=tuple(sorted(add - dele - pre)),
        virtual=True,
    )


def _undoes(inv_schema: Schema, args: Sequence[int], ga, state: State, after: State) -> bool:
    inv = inv_schema.ground([ga.args[i] for i in args])
    return inv.applicable(after) and inv.apply(after) == state


def derive_inverse_map(
    model: DomainModel,
    states_by_task: Sequence[tuple[Task, Sequence[State]]],
    more_states=None,
    given: Mapping[str, tuple[str, Sequence[int]]] = {},
    virtual: Mapping[str, Schema] = {},
) -> tuple[dict[str, InverseEntry], dict[str, Schema]]:
    """The inverse of every action of ``model``: ``given`` entries kept, the others derived or virtual.

    ``states_by_task`` are reachable states (with their task) to check candidates on; ``more_states(k)``,
    if given, yields further such pairs (round ``k`` = 1, 2, ...) while some action has not been applied
    in any state yet. An action never applied takes a candidate only if it is proven on the schemas alone,
    else the virtual inverse. Returns the map (in action order) and the virtual schemas it built.
    """
    schemas = list(model.schemas.values())
    alive: dict[str, list[tuple[Schema, tuple[int, ...]]]] = {}
    for a in schemas:
        if a.name not in given:
            alive[a.name] = _candidates(model, a, schemas)
    built: dict[str, Schema] = {}
    taken = set(model.schemas) | set(virtual)
    for a in schemas:
        if a.name in given:
            continue
        base = f"undo-{a.name}"
        name, k = base, 2
        while name in taken:
            name, k = f"{base}-{k}", k + 1
        taken.add(name)
        built[a.name] = virtual_inverse(model, a, name)
    checked = {a.name: 0 for a in schemas}
    virtual_exact = {a: True for a in built}

    def check(pairs) -> None:
        for task, states in pairs:
            for state in states:
                for ga in task.ground_actions:
                    if ga.name not in alive or not ga.applicable(state):
                        continue
                    after = ga.apply(state)
                    if after == state:
                        continue
                    checked[ga.name] += 1
                    alive[ga.name] = [c for c in alive[ga.name] if _undoes(c[0], c[1], ga, state, after)]
                    if virtual_exact[ga.name] and not _undoes(built[ga.name], range(len(ga.args)), ga, state, after):
                        virtual_exact[ga.name] = False

    check(states_by_task)
    k = 1
    while more_states is not None and k <= 3 and any(checked[a] == 0 for a in alive):
        check(more_states(k))
        k += 1
    out: dict[str, InverseEntry] = {}
    used: dict[str, Schema] = {}
    for a in schemas:
        if a.name in given:
            target, args = given[a.name]
            out[a.name] = InverseEntry(target, tuple(args), "given")
        elif alive[a.name] and checked[a.name]:
            b, args, _ = alive[a.name][0]
            out[a.name] = InverseEntry(b.name, args, "derived", checked[a.name])
        elif any(proven for _, _, proven in alive[a.name]):  # never applied: only a proven candidate
            b, args, _ = next(c for c in alive[a.name] if c[2])
            out[a.name] = InverseEntry(b.name, args, "derived", 0)
        else:
            v = built[a.name]
            used[v.name] = v
            out[a.name] = InverseEntry(v.name, tuple(range(a.arity)), "virtual", checked[a.name],
                                       virtual_exact[a.name])
    return out, used


def _lit(pred: str, terms: Sequence[str]) -> str:
    return "(" + " ".join((pred, *terms)) + ")"


def format_inverse_map(model: DomainModel, entries: Mapping[str, InverseEntry], virtual: Mapping[str, Schema]) -> str:
    """The map as domain.yaml text (``inverse:`` and ``virtual_actions:``), with a comment per entry."""
    lines = ["inverse:"]
    for name, e in entries.items():
        note = {"given": "from domain.yaml",
                "derived": f"derived, checked on {e.checked} applications" if e.checked else
                "derived from the schemas alone (the action never applied in the sampled states)",
                "virtual": f"no action undoes it: virtual, checked on {e.checked} applications"
                + ("" if e.exact else ", DOES NOT restore every sampled state: write one by hand")}[e.kind]
        args = ", ".join(str(i) for i in e.args)
        lines.append(f"  {name}: {{action: {e.action}, args: [{args}]}}  # {note}")
    if virtual:
        lines.append("virtual_actions:")
        for v in virtual.values():
            lines.append(f"  {v.name}:")
            params = ", ".join(f'"{p} - {t}"' for p, t in v.params)
            lines.append(f"    parameters: [{params}]")
            pre = [f'"{_lit(p, t)}"' for p, t in v.pre_pos] + [f'"(not {_lit(p, t)})"' for p, t in v.pre_neg]
            lines.append(f"    precondition: [{', '.join(pre)}]")
            lines.append(f"    add: [{', '.join(chr(34) + _lit(p, t) + chr(34) for p, t in v.add)}]")
            lines.append(f"    delete: [{', '.join(chr(34) + _lit(p, t) + chr(34) for p, t in v.delete)}]")
    return "\n".join(lines) + "\n"
