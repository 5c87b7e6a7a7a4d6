"""Formulas of the classical PDDL fragment: lifted (in schemas), ground (in actions and goals).

A **lifted** formula is a tuple over ``?var`` terms and constants:

- ``("atom", pred, terms)``, ``("=", t1, t2)``, ``("not", f)``, ``("and", (f, ...))``, ``("or", (f, ...))``,
  ``("imply", f, g)``, ``("forall", ((?v, type), ...), f)``, ``("exists", ((?v, type), ...), f)``.

A **ground** formula (`Cond`) is what the simulator evaluates against a state (a set of atom strings):

- an atom string ``"(on a b)"`` (true iff in the state: the closed-world assumption);
- ``("=", a, b)``: object identity (``a == b``);
- ``("not", g)``, ``("and", (g, ...))``, ``("or", (g, ...))``, ``("imply", g, h)``;
- ``("forall", label, ((binding, g), ...))`` and ``("exists", label, ((binding, g), ...))``: the
  quantifier expanded over the typed objects (domain constants included) at grounding time; ``label`` is
  the quantified formula as written (with the outer parameters bound), ``binding`` the instance's
  ``"?b = b2"`` text. Kept unexpanded in form so feedback can name the false instance.

`holds` evaluates, `failures` names what is false (for feedback), `render` writes PDDL text,
`conjuncts` splits a top-level conjunction of literals off a formula.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product
from typing import Any, Callable, Iterable, Sequence

__all__ = ["Cond", "Failure", "holds", "failures", "render", "render_lifted", "ground", "atoms_of",
           "map_lifted", "lifted_leaves", "lifted_predicates", "TRUE"]

Cond = Any  # str | tuple, see the module docstring
TRUE: Cond = ("and", ())


def _atom(name: str, args: Iterable[str]) -> str:
    return "(" + " ".join((name, *args)) + ")"


# ------------------------------------------------------------------------------------------ evaluate
def holds(g: Cond, s) -> bool:
    """Whether ground formula ``g`` is true in state ``s`` (a set of atoms)."""
    if g.__class__ is str:
        return g in s
    op = g[0]
    if op == "and":
        for x in g[1]:
            if not holds(x, s):
                return False
        return True
    if op == "not":
        return not holds(g[1], s)
    if op == "or":
        for x in g[1]:
            if holds(x, s):
                return True
        return False
    if op == "forall":
        for _, x in g[2]:
            if not holds(x, s):
                return False
        return True
    if op == "exists":
        for _, x in g[2]:
            if holds(x, s):
                return True
        return False
    if op == "imply":
        return not holds(g[1], s) or holds(g[2], s)
    if op == "=":
        return g[1] == g[2]
    raise ValueError(f"not a ground formula: {g!r}")  # pragma: no cover


def atoms_of(g: Cond, out: set | None = None) -> set:
    """Every atom a ground formula mentions."""
    out = set() if out is None else out
    if g.__class__ is str:
        out.add(g)
        return out
    op = g[0]
    if op in ("and", "or"):
        for x in g[1]:
            atoms_of(x, out)
    elif op == "not":
        atoms_of(g[1], out)
    elif op == "imply":
        atoms_of(g[1], out)
        atoms_of(g[2], out)
    elif op in ("forall", "exists"):
        for _, x in g[2]:
            atoms_of(x, out)
    return out


# ------------------------------------------------------------------------------------------- render
def render(g: Cond) -> str:
    """PDDL text of a ground formula (quantifiers as written, by their label)."""
    if g.__class__ is str:
        return g
    op = g[0]
    if op in ("and", "or"):
        return f"({op} {' '.join(render(x) for x in g[1])})" if g[1] else f"({op})"
    if op == "not":
        return f"(not {render(g[1])})"
    if op == "imply":
        return f"(imply {render(g[1])} {render(g[2])})"
    if op in ("forall", "exists"):
        return g[1]
    if op == "=":
        return f"(= {g[1]} {g[2]})"
    raise ValueError(f"not a ground formula: {g!r}")  # pragma: no cover


def render_lifted(f, binding: dict[str, str] | None = None) -> str:
    """PDDL text of a lifted formula, with the terms in ``binding`` replaced."""
    b = binding or {}
    op = f[0]
    if op == "atom":
        return _atom(f[1], (b.get(t, t) for t in f[2]))
    if op == "=":
        return f"(= {b.get(f[1], f[1])} {b.get(f[2], f[2])})"
    if op == "not":
        return f"(not {render_lifted(f[1], b)})"
    if op in ("and", "or"):
        return f"({op} {' '.join(render_lifted(x, b) for x in f[1])})" if f[1] else f"({op})"
    if op == "imply":
        return f"(imply {render_lifted(f[1], b)} {render_lifted(f[2], b)})"
    if op in ("forall", "exists"):
        inner = {k: v for k, v in b.items() if k not in {v_ for v_, _ in f[1]}}
        head = " ".join(f"{v} - {t}" for v, t in f[1])
        return f"({op} ({head}) {render_lifted(f[2], inner)})"
    raise ValueError(f"not a lifted formula: {f!r}")  # pragma: no cover


# ------------------------------------------------------------------------------------------- ground
def ground(f, binding: dict[str, str], objects_of: Callable[[str], Sequence[str]],
           fixed: Callable[[str], bool | None] | None = None):
    """The ground formula of lifted ``f`` under ``binding``; quantifiers expand over ``objects_of(type)``.

    With ``fixed`` (an atom's truth where it is fixed, i.e. a static atom; None elsewhere) the formula is
    simplified while it is grounded, as planners do: static atoms and (in)equalities are decided, an
    implication with a false antecedent is not expanded, a quantifier keeps only its undecided instances
    (with their bindings). The result is then True, False or a ground formula."""
    if fixed is None:
        return _ground_full(f, binding, objects_of)
    op = f[0]
    if op == "atom":
        a = _atom(f[1], [binding.get(t, t) for t in f[2]])
        v = fixed(a)
        return a if v is None else v
    if op == "=":
        return binding.get(f[1], f[1]) == binding.get(f[2], f[2])
    if op == "not":
        x = ground(f[1], binding, objects_of, fixed)
        return (not x) if x is True or x is False else ("not", x)
    if op in ("and", "or"):
        absorbing = op == "or"
        out = []
        for y in f[1]:
            x = ground(y, binding, objects_of, fixed)
            if x is absorbing:
                return absorbing
            if x is not (not absorbing):
                out.append(x)
        if not out:
            return not absorbing
        return out[0] if len(out) == 1 else (op, tuple(out))
    if op == "imply":
        a = ground(f[1], binding, objects_of, fixed)
        if a is False:
            return True
        b = ground(f[2], binding, objects_of, fixed)
        if a is True or b is False:
            return b if a is True else (("not", a) if a is not False else True)
        if b is True:
            return True
        return ("imply", a, b)
    if op in ("forall", "exists"):
        variables = f[1]
        absorbing = op == "exists"
        pools = [objects_of(t) for _, t in variables]
        inst = []
        b = dict(binding)
        for combo in product(*pools):
            for (v, _), o in zip(variables, combo):
                b[v] = o
            x = ground(f[2], b, objects_of, fixed)
            if x is absorbing:
                return absorbing
            if x is not (not absorbing):
                inst.append((", ".join(f"{v} = {o}" for (v, _), o in zip(variables, combo)), x))
        if not inst:
            return not absorbing
        return (op, render_lifted(f, binding), tuple(inst))
    raise ValueError(f"not a lifted formula: {f!r}")  # pragma: no cover


def _ground_full(f, binding: dict[str, str], objects_of: Callable[[str], Sequence[str]]) -> Cond:
    op = f[0]
    if op == "atom":
        return _atom(f[1], (binding.get(t, t) for t in f[2]))
    if op == "=":
        return ("=", binding.get(f[1], f[1]), binding.get(f[2], f[2]))
    if op == "not":
        return ("not", _ground_full(f[1], binding, objects_of))
    if op in ("and", "or"):
        return (op, tuple(_ground_full(x, binding, objects_of) for x in f[1]))
    if op == "imply":
        return ("imply", _ground_full(f[1], binding, objects_of), _ground_full(f[2], binding, objects_of))
    if op in ("forall", "exists"):
        variables = f[1]
        label = render_lifted(f, binding)
        pools = [objects_of(t) for _, t in variables]
        inst = []
        for combo in product(*pools):
            b = dict(binding)
            b.update({v: o for (v, _), o in zip(variables, combo)})
            text = ", ".join(f"{v} = {o}" for (v, _), o in zip(variables, combo))
            inst.append((text, _ground_full(f[2], b, objects_of)))
        return (op, label, tuple(inst))
    raise ValueError(f"not a lifted formula: {f!r}")  # pragma: no cover


def map_lifted(f, leaf: Callable[[tuple, frozenset, bool], Any], bound: frozenset = frozenset(),
               negated: bool = False):
    """The one walk over a lifted formula: ``f`` rebuilt with every leaf (an ``atom`` or ``=`` node)
    replaced by ``leaf(node, bound, negated)``, depth first, left to right. ``bound`` holds the variables
    the formula's own quantifiers bind where the leaf stands; ``negated`` tells whether it occurs
    negatively (under an odd number of ``not`` and implication antecedents). Every other reading of a
    lifted formula (`lifted_leaves`, `lifted_predicates`, `lifted_literals`, `lifted_terms`, the name checks
    and the renaming of `ip_runtime.sim.models`) is this walk."""
    op = f[0]
    if op == "atom" or op == "=":
        return leaf(f, bound, negated)
    if op == "not":
        return ("not", map_lifted(f[1], leaf, bound, not negated))
    if op in ("and", "or"):
        return (op, tuple(map_lifted(x, leaf, bound, negated) for x in f[1]))
    if op == "imply":
        return ("imply", map_lifted(f[1], leaf, bound, not negated), map_lifted(f[2], leaf, bound, negated))
    if op in ("forall", "exists"):
        return (op, f[1], map_lifted(f[2], leaf, bound | {v for v, _ in f[1]}, negated))
    raise ValueError(f"not a lifted formula: {f!r}")  # pragma: no cover


def lifted_leaves(f) -> list[tuple[tuple, frozenset, bool]]:
    """``(leaf, bound variables, occurs negatively)`` for every ``atom`` and ``=`` node of a lifted formula,
    in the order `map_lifted` visits them."""
    out: list[tuple[tuple, frozenset, bool]] = []

    def visit(node, bound, negated):
        out.append((node, bound, negated))
        return node

    map_lifted(f, visit)
    return out


def lifted_predicates(f, negated: bool = False, out: list | None = None) -> list[tuple[str, bool]]:
    """``(predicate, occurs negatively)`` for every atom of a lifted formula (for stratification)."""
    out = [] if out is None else out
    out += [(node[1], neg != negated) for node, _, neg in lifted_leaves(f) if node[0] == "atom"]
    return out


def lifted_literals(f) -> Iterable[tuple[str, tuple[str, ...]]]:
    """Every ``(pred, terms)`` of a lifted formula (for name checks)."""
    return [(node[1], node[2]) for node, _, _ in lifted_leaves(f) if node[0] == "atom"]


def lifted_terms(f) -> Iterable[str]:
    """Every term of a lifted formula that is not bound by one of its own quantifiers."""
    out: list[str] = []
    for node, bound, _ in lifted_leaves(f):
        out += [t for t in (node[2] if node[0] == "atom" else node[1:]) if t not in bound]
    return out


# ------------------------------------------------------------------------------------------ explain
@dataclass(frozen=True)
class Failure:
    """One false part of a formula, for feedback.

    ``kind``: ``missing`` (an atom that must hold), ``present`` (an atom that must not hold), ``equal``
    (``(= a b)`` with different objects), ``distinct`` (``(not (= a a))``), ``or`` (no branch holds;
    ``parts`` are the branches), ``forall`` (an instance is false: ``binding`` names it, ``parts`` what
    is false in it), ``exists`` (no instance holds), ``not`` (a negated formula holds), ``imply`` (the
    antecedent holds, the consequent does not: ``parts`` what is false in it).
    ``text`` is the one-string form used in ``unsatisfied`` lists.
    """

    kind: str
    text: str
    formula: str = ""
    parts: tuple = ()
    binding: str = ""


def failures(g: Cond, s) -> list[Failure]:
    """What is false in ground formula ``g`` in state ``s`` ([] if it holds), conjunct by conjunct."""
    if g.__class__ is str:
        return [] if g in s else [Failure("missing", g, g)]
    op = g[0]
    if op == "and":
        out: list[Failure] = []
        for x in g[1]:
            out += failures(x, s)
        return out
    if holds(g, s):
        return []
    if op == "=":
        return [Failure("equal", render(g), render(g))]
    if op == "not":
        inner = g[1]
        if inner.__class__ is str:
            return [Failure("present", f"(not {inner})", inner)]
        if inner[0] == "=":
            return [Failure("distinct", f"(not {render(inner)})", render(inner))]
        return [Failure("not", f"(not {render(inner)})", render(inner))]
    if op == "or":
        text = render(g)
        return [Failure("or", text, text, tuple(render(x) for x in g[1]))]
    if op == "forall":
        for binding, x in g[2]:
            if not holds(x, s):
                sub = failures(x, s)
                inner = ", ".join(f.text for f in sub)
                return [Failure("forall", f"{g[1]} with {binding}: {inner}", g[1], tuple(sub), binding)]
    if op == "exists":
        return [Failure("exists", g[1], g[1])]
    if op == "imply":
        sub = failures(g[2], s)
        return [Failure("imply", render(g), render(g), tuple(sub), render(g[1]))]
    return [Failure("not", render(g), render(g))]  # pragma: no cover


def simplify(g: Cond, fixed: Callable[[str], bool | None] | None = None):
    """``g`` with its (in)equalities decided: True, False, or a ground formula without them. ``fixed``
    decides atoms too where it returns a bool (static atoms: their truth in the initial state)."""
    if g.__class__ is str:
        if fixed is not None:
            v = fixed(g)
            if v is not None:
                return v
        return g
    op = g[0]
    if op == "=":
        return g[1] == g[2]
    if op == "not":
        x = simplify(g[1], fixed)
        return (not x) if x is True or x is False else ("not", x)
    if op in ("and", "or", "forall", "exists"):
        items = g[1] if op in ("and", "or") else [x for _, x in g[2]]
        absorbing = op in ("or", "exists")  # True absorbs a disjunction, False a conjunction
        out = []
        for x in items:
            x = simplify(x, fixed)
            if x is absorbing:
                return absorbing
            if x is not (not absorbing):
                out.append(x)
        if not out:
            return not absorbing
        if op in ("forall", "exists"):  # the undecided instances, with their bindings
            kept = []
            for binding, x in g[2]:
                y = simplify(x, fixed)
                if y is not (not absorbing):
                    kept.append((binding, y))
            return (op, g[1], tuple(kept))
        return out[0] if len(out) == 1 else (op, tuple(out))
    if op == "imply":
        a, b = simplify(g[1], fixed), simplify(g[2], fixed)
        if a is False or b is True:
            return True
        if a is True:
            return b
        if b is False:
            return ("not", a)
        return ("imply", a, b)
    return g  # pragma: no cover


def conjunction_of_literals(g: Cond) -> tuple[list[str], list[str]] | None:
    """``(positive atoms, negative atoms)`` when ``g`` is an atom, a negated atom or a conjunction of
    them (nested conjunctions and ``forall`` included); None otherwise."""
    pos: list[str] = []
    neg: list[str] = []
    stack = [g]
    while stack:
        x = stack.pop()
        if x.__class__ is str:
            pos.append(x)
        elif x[0] == "and":
            stack.extend(x[1])
        elif x[0] == "forall":
            stack.extend(y for _, y in x[2])
        elif x[0] == "not" and x[1].__class__ is str:
            neg.append(x[1])
        else:
            return None
    return pos, neg
