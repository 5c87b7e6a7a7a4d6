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

import json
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
    kind: str  # "given" (domain.yaml), "derived" (a PDDL action), "virtual" (built here), "none" (no inverse)
    checked: int = 0  # applications of the action it was checked on
    exact: bool = True  # restored every sampled state
    reason: str = ""  # kind "none": why the action has no inverse, one line
    given: bool = False  # kind "none": declared in domain.yaml (``<action>: none``)

    @property
    def exists(self) -> bool:
        return self.kind != "none"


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


def _ground_lits(a: Schema, ga, lits: Iterable[Literal_]) -> dict[str, Literal_]:
    """Ground atom of ``ga`` -> the schema literal it comes from."""
    binding = {v: x for (v, _), x in zip(a.params, ga.args)}
    out: dict[str, Literal_] = {}
    for p, terms in lits:
        out.setdefault("(" + " ".join((p, *(binding.get(t, t) for t in terms))) + ")", (p, terms))
    return out


def _why_not(a: Schema, ga, state: State, back: State | None, collision: State | None) -> str:
    """One line: why no inverse of ``a`` restores every state, from the first sampled state where its virtual
    inverse fails (``back`` is what the virtual inverse gave, None if it did not apply) and, if found, a
    second sampled state ``collision`` that ``ga`` takes to the same successor."""
    dels = _ground_lits(a, ga, a.delete)
    adds = _ground_lits(a, ga, a.add)
    pre = _ground_lits(a, ga, a.pre_pos)
    causes: list[str] = []
    differing = sorted(state ^ back) if back is not None else []
    if collision is not None:
        differing = sorted(state ^ collision) or differing
    for x in differing:
        if x in dels and x not in pre and x not in adds:
            causes.append(f"{a.name} deletes {_lit(*dels[x])} without requiring it: whether it held before is lost")
        elif x in adds and x not in dels:
            causes.append(f"{a.name} adds {_lit(*adds[x])} without requiring it false: whether it held before is lost")
    if not causes:
        causes.append(f"the state after {a.name} does not determine the state before it")
    why = "; ".join(dict.fromkeys(causes))
    if collision is not None:
        diff = " ".join(sorted(state ^ collision))
        return (f"{why} (not injective: {ga} takes two sampled states, differing in {diff}, to the same state)")
    return f"{why} (no action or virtual inverse restores the state in {ga}'s sampled applications)"


def derive_inverse_map(
    model: DomainModel,
    states_by_task: Sequence[tuple[Task, Sequence[State]]],
    more_states=None,
    given: Mapping[str, tuple[str, Sequence[int]] | str] = {},
    virtual: Mapping[str, Schema] = {},
) -> tuple[dict[str, InverseEntry], dict[str, Schema]]:
    """The inverse of every action of ``model``: ``given`` entries kept, the others derived, virtual or none.

    ``states_by_task`` are reachable states (with their task) to check candidates on; ``more_states(k)``,
    if given, yields further such pairs (round ``k`` = 1, 2, ...) while some action has not been applied
    in any state yet. An action never applied takes a candidate only if it is proven on the schemas alone,
    else the virtual inverse. An action that neither a real action nor its virtual inverse undoes in every
    sampled application has none (kind ``none``, with the reason). A ``given`` value that is a string
    declares that the action has no inverse, for that reason. Returns the map (in action order) and the virtual schemas it used.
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
    failure: dict[str, tuple] = {}  # action -> (ground action, state, what the virtual inverse gave)
    seen: dict[str, dict[State, State]] = {a: {} for a in built}  # successor -> a state before it
    collision: dict[str, tuple] = {}  # action -> (ground action, state, another state with the same successor)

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
                    if ga.name not in collision:
                        other = seen[ga.name].setdefault(after, state)
                        if other != state:
                            collision[ga.name] = (ga, state, other)
                    if virtual_exact[ga.name] and not _undoes(built[ga.name], range(len(ga.args)), ga, state, after):
                        virtual_exact[ga.name] = False
                        inv = built[ga.name].ground(ga.args)
                        failure[ga.name] = (ga, state, inv.apply(after) if inv.applicable(after) else None)

    check(states_by_task)
    k = 1
    while more_states is not None and k <= 3 and any(checked[a] == 0 for a in alive):
        check(more_states(k))
        k += 1
    out: dict[str, InverseEntry] = {}
    used: dict[str, Schema] = {}
    for a in schemas:
        if a.name in given:
            if isinstance(given[a.name], str):
                out[a.name] = InverseEntry("", (), "none", reason=given[a.name], given=True)
                continue
            target, args = given[a.name]
            out[a.name] = InverseEntry(target, tuple(args), "given")
        elif alive[a.name] and checked[a.name]:
            b, args, _ = alive[a.name][0]
            out[a.name] = InverseEntry(b.name, args, "derived", checked[a.name])
        elif any(proven for _, _, proven in alive[a.name]):  # never applied: only a proven candidate
            b, args, _ = next(c for c in alive[a.name] if c[2])
            out[a.name] = InverseEntry(b.name, args, "derived", 0)
        elif virtual_exact[a.name]:
            v = built[a.name]
            used[v.name] = v
            out[a.name] = InverseEntry(v.name, tuple(range(a.arity)), "virtual", checked[a.name])
        else:
            ga, state, back = failure[a.name]
            other = None
            if a.name in collision:
                ga, state, other = collision[a.name]
            out[a.name] = InverseEntry("", (), "none", checked[a.name], exact=False,
                                       reason=_why_not(a, ga, state, back if other is None else None, other))
    return out, used


def _lit(pred: str, terms: Sequence[str]) -> str:
    return "(" + " ".join((pred, *terms)) + ")"


def format_inverse_map(model: DomainModel, entries: Mapping[str, InverseEntry], virtual: Mapping[str, Schema]) -> str:
    """The map as domain.yaml text (``inverse:`` and ``virtual_actions:``), with a comment per entry."""
    lines = ["inverse:"]
    for name, e in entries.items():
        if e.kind == "none":
            where = "declared in domain.yaml" if e.given else (
                f"checked on {e.checked} applications" if e.checked else "never applied in the sampled states")
            lines.append(f"  {name}: {{none: {json.dumps(e.reason)}}}  # no inverse ({where}): the inverse-prompt "
                         "method judges its steps by its no_inverse setting")
            continue
        note = {"given": "from domain.yaml",
                "derived": f"derived, checked on {e.checked} applications" if e.checked else
                "derived from the schemas alone (the action never applied in the sampled states)",
                "virtual": f"no action undoes it: virtual, checked on {e.checked} applications"
                if e.checked else "no action undoes it: virtual (the action never applied in the sampled states)"
                }[e.kind]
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
