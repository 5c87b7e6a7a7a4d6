"""PDDL domains and problems loaded through the `pddl` parser, grounded into set algebra.

A state is a frozenset of ground atoms written canonically as strings, ``"(on b1 b2)"`` (closed world:
an atom not in the set is false). Derived atoms (``:derived``) are part of the state: they are
recomputed after every action and never appear in effects.

**The representation** (what `inverse`, `planner` and the validators build on):

- `Schema` (lifted) keeps the conjunctive part of the precondition as ``pre_pos``/``pre_neg`` literal
  tuples and the unconditional effect as ``add``/``delete``; everything else goes into ``eq`` (top-level
  ``(= ?x ?y)`` / ``(not (= ?x ?y))`` literals), ``pre_rest`` (the non-literal conjuncts as one lifted
  formula of `ip_runtime.sim.logic`, None if none), ``effects`` (`LiftedEffect`: the ``forall``/``when``
  effects flattened into ``(variables, condition, add, delete)``) and ``cost`` (``(increase (total-cost)
  N)``). ``is_strips`` is true when ``eq``, ``pre_rest`` and ``effects`` are empty.
- `GroundAction` keeps ``pre_pos``/``pre_neg`` (atom sets), an optional ground precondition formula
  ``pre`` (a `logic.Cond`; None for a conjunction of literals), ``add``/``delete`` (the unconditional
  effect; universal effects without a condition are folded in here) and ``cond_effects``, a tuple of
  ``(condition, add, delete)`` (condition a `logic.Cond`), plus ``cost`` (None when the domain has no
  action costs). ``effects`` gives ``((None, add, delete), *cond_effects)``: the unconditional one first.
  ``is_strips`` tells whether it is plain STRIPS (``pre`` None and no conditional effect).

The semantic rules (those of Fast Downward, VAL and unified-planning):

- an action is applicable when every positive precondition is in the state, no negative one is, and
  ``pre`` holds (``=`` is object identity; ``forall``/``exists`` range over the typed objects, domain
  constants included);
- applying it evaluates every effect condition in the state *before* the action, then removes the
  deletes of the unconditional and of every triggered effect and adds their adds (delete before add: an
  atom both deleted and added, as in ``(move robot1 room1 room1)``, stays true); then the derived
  predicates are recomputed, stratum by stratum, to a fixpoint;
- a goal holds when every positive goal atom is in the state, no negative one is, and the goal's
  formula (``goal_formula``, None for a conjunction of literals) holds.

Supported PDDL: the classical fragment (:strips, :typing, :negative-preconditions,
:disjunctive-preconditions, :equality, :existential-/:universal-/:quantified-preconditions,
:conditional-effects, :derived-predicates (stratified), :adl, :action-costs), with domain constants and
``either`` types. Numeric fluents (other than action costs), durative actions and the other temporal,
probabilistic or non-deterministic constructs are refused in one line naming the construct. Quirks of
published files that planners accept are accepted with one warning line per file (`_normalize`).
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import re
import sys
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

from pddl.logic.base import And, Not
from pddl.logic.predicates import Predicate
from pddl.logic.terms import Constant, Variable

from ip_runtime.core.errors import InputError
from ip_runtime.sim import logic

__all__ = [
    "Atom",
    "State",
    "Schema",
    "GroundAction",
    "DomainModel",
    "ProblemModel",
    "Task",
    "atom",
    "parse_atom",
    "canonical",
    "format_state",
    "diff_states",
]

Atom = str
State = frozenset[str]

_TOKEN = re.compile(r"[^\s()]+")


def atom(name: str, *args: str) -> Atom:
    """The canonical text of a ground atom or action: ``(name a1 a2)``, lower case, single spaces."""
    return "(" + " ".join((name, *args)).lower() + ")"


def parse_atom(text: str) -> tuple[str, tuple[str, ...]]:
    """Parse ``(name a1 a2)`` (any spacing and case) into ``(name, (a1, a2))``.

    Raises InputError for anything that is not one flat parenthesised list of names.
    """
    s = text.strip()
    if not (s.startswith("(") and s.endswith(")")) or s.count("(") != 1 or s.count(")") != 1:
        raise InputError(f"not an atom of the form (name arg ...): {text.strip()!r}")
    tokens = _TOKEN.findall(s[1:-1].lower())
    if not tokens:
        raise InputError(f"empty atom: {text.strip()!r}")
    return tokens[0], tuple(tokens[1:])


def canonical(text: str) -> Atom:
    name, args = parse_atom(text)
    return atom(name, *args)


def format_state(state: Iterable[Atom]) -> str:
    """Atoms sorted and joined by spaces: a stable, readable form for prompts and logs."""
    return " ".join(sorted(state))


def diff_states(a: Iterable[Atom], b: Iterable[Atom]) -> tuple[list[Atom], list[Atom]]:
    """Atoms only in ``a`` and atoms only in ``b``, each sorted."""
    sa, sb = frozenset(a), frozenset(b)
    return sorted(sa - sb), sorted(sb - sa)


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

    def ground(self, args: Sequence[str], task: "Task | None" = None, prune: bool = False) -> "GroundAction":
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


# ---------------------------------------------------------------------------------------------- domain
def _term(t) -> str:
    if isinstance(t, Variable):
        return "?" + str(t.name).lower()
    if isinstance(t, Constant):
        return str(t.name).lower()
    raise InputError(f"unsupported term {t!r}")  # pragma: no cover - the parser only yields these two


def _terms(pred: Predicate) -> tuple[str, ...]:
    return tuple(_term(t) for t in pred.terms)


_NUMERIC = ("LesserThan", "LesserEqualThan", "GreaterThan", "GreaterEqualThan", "EqualTo", "Assign", "ScaleUp",
            "ScaleDown", "Increase", "Decrease")


def _numeric_refusal(f, where: str) -> InputError:
    return InputError(f"{where}: numeric fluents are not supported (only action costs, (increase (total-cost) "
                      f"...)): {_clip(str(f))}")


def _clip(text: str, n: int = 120) -> str:
    text = " ".join(text.split())
    return text if len(text) <= n else text[:n] + "..."


def _vars(variables) -> tuple[tuple[str, str], ...]:
    """Quantified variables in name order (the parser hands back a set)."""
    return tuple(sorted(("?" + str(v.name).lower(), _type_of(v)) for v in variables))


def _lift(f, where: str):
    """A `pddl` formula as a lifted formula of `ip_runtime.sim.logic`."""
    name = type(f).__name__
    if isinstance(f, Predicate):
        return ("atom", str(f.name).lower(), _terms(f))
    if name == "EqualTo" and hasattr(f, "left"):  # object (in)equality, not the numeric one
        return ("=", _term(f.left), _term(f.right))
    if isinstance(f, Not):
        return ("not", _lift(f.argument, where))
    if isinstance(f, And):
        return ("and", tuple(_lift(x, where) for x in f.operands))
    if name == "Or":
        return ("or", tuple(_lift(x, where) for x in f.operands))
    if name == "Imply":
        a, b = f.operands
        return ("imply", _lift(a, where), _lift(b, where))
    if name in ("ForallCondition", "ExistsCondition"):
        return ("forall" if name == "ForallCondition" else "exists", _vars(f.variables), _lift(f.condition, where))
    if name in _NUMERIC:
        raise _numeric_refusal(f, where)
    raise InputError(f"{where}: unsupported construct {name}: {_clip(str(f))}")


def _split_precondition(formula, where: str):
    """(positive literals, negative literals, (in)equalities, the rest as one lifted formula or None)."""
    pos: list[Literal_] = []
    neg: list[Literal_] = []
    eq: list[tuple[bool, str, str]] = []
    rest: list = []
    if formula is None or (type(formula).__name__ == "Or" and not formula.operands):  # "()": none
        return pos, neg, eq, None
    stack = [formula]
    while stack:
        f = stack.pop(0)
        if isinstance(f, And):
            stack[0:0] = list(f.operands)
            continue
        g = _lift(f, where)
        if g[0] == "atom":
            pos.append((g[1], g[2]))
        elif g[0] == "not" and g[1][0] == "atom":
            neg.append((g[1][1], g[1][2]))
        elif g[0] == "=":
            eq.append((True, g[1], g[2]))
        elif g[0] == "not" and g[1][0] == "=":
            eq.append((False, g[1][1], g[1][2]))
        else:
            rest.append(g)
    return pos, neg, eq, (None if not rest else rest[0] if len(rest) == 1 else ("and", tuple(rest)))


def _cost_value(f, where: str):
    """The amount of ``(increase (total-cost) X)``: a number or ``("fn", name, terms)``."""
    amount = f.operands[1]
    kind = type(amount).__name__
    if kind == "NumericValue":
        v = amount.value
        return int(v) if float(v).is_integer() else float(v)
    if kind == "NumericFunction":
        return ("fn", str(amount.name).lower(), tuple(_term(t) for t in amount.terms))
    raise InputError(f"{where}: action costs must be a number or a function term, got {_clip(str(amount))}")


def _lift_effect(formula, where: str):
    """(unconditional add, unconditional delete, [LiftedEffect], cost) of an action's effect."""
    add: list[Literal_] = []
    delete: list[Literal_] = []
    effects: list[LiftedEffect] = []
    cost: list = []

    def walk(f, variables: tuple, cond: list) -> None:
        name = type(f).__name__
        if isinstance(f, And):
            for x in f.operands:
                walk(x, variables, cond)
            return
        if name == "Forall":
            walk(f.effect, variables + _vars(f.variables), cond)
            return
        if name == "When":
            walk(f.effect, variables, cond + [_lift(f.condition, where)])
            return
        if name == "Or" and not f.operands:  # an empty effect, "()"
            return
        if _is_cost(f):
            if variables or cond:
                raise InputError(f"{where}: action costs inside forall/when effects are not supported")
            cost.append(_cost_value(f, where))
            return
        if name in _NUMERIC:
            raise _numeric_refusal(f, where)
        if name == "OneOf":
            raise InputError(f"{where}: non-deterministic effects (oneof) are not supported: {_clip(str(f))}")
        if isinstance(f, Predicate):
            lit, target = (str(f.name).lower(), _terms(f)), "add"
        elif isinstance(f, Not) and isinstance(f.argument, Predicate):
            lit, target = (str(f.argument.name).lower(), _terms(f.argument)), "delete"
        else:
            raise InputError(f"{where}: unsupported effect {name}: {_clip(str(f))}")
        if not variables and not cond:
            (add if target == "add" else delete).append(lit)
            return
        c = None if not cond else cond[0] if len(cond) == 1 else ("and", tuple(cond))
        effects.append(LiftedEffect(variables, c, (lit,) if target == "add" else (),
                                    (lit,) if target == "delete" else ()))

    if formula is not None:
        walk(formula, (), [])
    # merge the effects of one forall/when into one LiftedEffect each (same variables and condition)
    merged: dict[tuple, list[list]] = {}
    for e in effects:
        slot = merged.setdefault((e.variables, e.condition), [[], []])
        slot[0] += e.add
        slot[1] += e.delete
    out = tuple(LiftedEffect(v, c, tuple(a), tuple(d)) for (v, c), (a, d) in merged.items())
    total = None
    if cost:
        total = cost[0] if len(cost) == 1 else ("sum", tuple(cost))
    return add, delete, out, total


def _literals(formula, where: str) -> tuple[list[Literal_], list[Literal_]]:
    """Split a conjunction of literals (``:init``) into positive and negative literals."""
    if formula is None:
        return [], []
    parts = formula.operands if isinstance(formula, And) else (formula,)
    pos: list[Literal_] = []
    neg: list[Literal_] = []
    for f in parts:
        if _is_cost(f):
            continue
        if isinstance(f, Predicate):
            pos.append((str(f.name).lower(), _terms(f)))
        elif isinstance(f, Not) and isinstance(f.argument, Predicate):
            neg.append((str(f.argument.name).lower(), _terms(f.argument)))
        elif isinstance(f, And):
            p, n = _literals(f, where)
            pos += p
            neg += n
        else:
            raise InputError(f"{where}: only literals are allowed here, got {type(f).__name__}: {_clip(str(f))}")
    return pos, neg


# Requirements the reader and the simulator support; anything else is refused by name before parsing.
# :numeric-fluents/:fluents are accepted as declared: numeric constructs other than action costs are
# refused where they are used, by name.
SUPPORTED_REQUIREMENTS = (":strips", ":typing", ":negative-preconditions", ":disjunctive-preconditions", ":equality",
                          ":existential-preconditions", ":universal-preconditions", ":quantified-preconditions",
                          ":conditional-effects", ":derived-predicates", ":adl", ":action-costs",
                          ":numeric-fluents", ":fluents")
_REFUSED_REQUIREMENTS = {
    ":durative-actions": "durative actions", ":duration-inequalities": "duration inequalities",
    ":continuous-effects": "continuous effects", ":timed-initial-literals": "timed initial literals",
    ":preferences": "preferences", ":constraints": "state trajectory constraints",
    ":non-deterministic": "non-deterministic effects", ":probabilistic-effects": "probabilistic effects",
    ":object-fluents": "object fluents",
}
_IMPLIED = {
    ":adl": {":strips", ":typing", ":negative-preconditions", ":disjunctive-preconditions", ":equality",
             ":existential-preconditions", ":universal-preconditions", ":quantified-preconditions",
             ":conditional-effects"},
    ":quantified-preconditions": {":existential-preconditions", ":universal-preconditions"},
    ":fluents": {":numeric-fluents"},
}
# what a requirement's use looks like in a (comment-free, lower case) file
_USES = (
    (":typing", re.compile(r"\(\s*:types\b|[^\s(]\s+-\s+[a-z(]")),
    (":disjunctive-preconditions", re.compile(r"\(\s*(?:or|imply)[\s()]")),
    (":existential-preconditions", re.compile(r"\(\s*exists[\s(]")),
    (":universal-preconditions", re.compile(r"\(\s*forall[\s(]")),
    (":conditional-effects", re.compile(r"\(\s*when[\s(]")),
    (":equality", re.compile(r"\(\s*=\s*[?a-z]")),
    (":derived-predicates", re.compile(r"\(\s*:derived[\s(]")),
    (":action-costs", re.compile(r"\btotal-cost\b")),
)
_COMMENT = re.compile(r";[^\n]*")
_REQUIREMENTS = re.compile(r"\(\s*:requirements\b([^()]*)\)")
_warned: set[tuple[str, str]] = set()
log = logging.getLogger(__name__)


def _precheck(text: str, source: str) -> None:
    """Errors the parser reports badly, found first: unbalanced parentheses (at the line where the
    unclosed ``(`` is, judged by indentation), unsupported requirements and constructs (by name)."""
    lines = _COMMENT.sub("", text).split("\n")
    depth = 0
    starts: list[int] = []  # depth at the start of each line
    opened: list[int] = []  # line numbers of the '(' still open
    negative = None  # the first line where more ')' than '(' have been seen
    for i, line in enumerate(lines, start=1):
        starts.append(depth)
        for ch in line:
            if ch == "(":
                depth += 1
                opened.append(i)
            elif ch == ")":
                depth -= 1
                if opened:
                    opened.pop()
                elif negative is None:
                    negative = i
    if negative is not None or depth < 0:
        raise InputError("PDDL syntax error: unbalanced ')': it closes a '(' that is not open",
                         source=source, line=_unbalanced_line(lines, starts, deeper=False) or negative)
    if depth > 0:
        raise InputError(
            f"PDDL syntax error: missing ')': the '(' opened here is never closed ({depth} unclosed at the end)",
            source=source, line=_unbalanced_line(lines, starts, deeper=True) or opened[-1],
        )
    joined = "\n".join(lines)
    m = re.search(r"\(\s*:(durative-action|process|event)\b", joined, flags=re.I)
    if m:
        raise InputError(f"durative actions, processes and events are not supported (:{m.group(1).lower()}): "
                         "only classical planning", source=source, line=joined[: m.start()].count("\n") + 1)
    m = re.search(r"\(\s*:requirements\b([^()]*)\)", joined, flags=re.I)
    if m:
        for req in m.group(1).split():
            r = req.lower()
            if r in _REFUSED_REQUIREMENTS:
                raise InputError(f"{_REFUSED_REQUIREMENTS[r]} ({req}) are not supported: only classical planning",
                                 source=source, line=joined[: m.start()].count("\n") + 1)
            if r not in SUPPORTED_REQUIREMENTS:
                line = joined[: m.start()].count("\n") + 1
                raise InputError(
                    f"unsupported requirement {req} (supported: {', '.join(SUPPORTED_REQUIREMENTS)})",
                    source=source, line=line,
                )


def _normalize(text: str, source: str, kind: str) -> str:
    """``text`` (comment-free is not required; lower case) rewritten so that `pddl` reads what Fast
    Downward, VAL and unified-planning read, with one warning line per file naming the quirks:

    - requirements used but not declared (inferred from use, added to ``:requirements``; a file without
      ``:requirements`` gets one);
    - ``object`` listed among the declared types (``(:types room object robot)``): dropped, it is the root;
    - an empty ``(:predicates)``: dropped.

    A file without any of these is returned unchanged (the common, fast case: a few regex scans)."""
    quirks: list[str] = []
    body = _COMMENT.sub("", text) if ";" in text else text
    if kind == "domain":
        m = _REQUIREMENTS.search(body)
        declared: set[str] = set(m.group(1).split()) if m else set()
        have = set(declared)
        for r in declared:
            have |= _IMPLIED.get(r, set())
        needed = [r for r, pattern in _USES if r not in have and pattern.search(body)]
        if ":universal-preconditions" in needed or ":conditional-effects" not in have:
            # a forall in an effect is a conditional effect, one in a precondition a universal precondition
            where = {_clause_of(body, m.start()) for m in re.finditer(r"\(\s*forall[\s(]", body)}
            if ":universal-preconditions" in needed and where == {"effect"}:
                needed.remove(":universal-preconditions")
            if "effect" in where and ":conditional-effects" not in have and ":conditional-effects" not in needed:
                needed.append(":conditional-effects")
        fm = re.search(r"\(\s*:functions\b", body)
        if fm and ":numeric-fluents" not in have:
            names = re.findall(r"\(\s*([^\s()]+)", body[fm.end(): _section_end(body, fm.start())])
            if any(n != "total-cost" for n in names):
                needed.append(":numeric-fluents")  # `pddl` wants it for any function
        silent = [r for r in needed if r == ":numeric-fluents" and ":action-costs" in have]  # as :action-costs means it
        needed = [r for r in needed if r not in silent]
        tm = re.search(r"\(\s*:types\b", body)
        if tm:
            end = _section_end(body, tm.start())
            section = body[tm.end(): end]
            if "(" not in section:  # (either ...) parents are left to the parser
                fixed, notes = _fix_types(section.split())
                if notes:
                    body = body[: tm.end()] + " " + fixed + " " + body[end:]
                    quirks += notes
        if ":action" in body:
            body = _complete_actions(body)
        body, note = _reorder_sections(body)
        if note:
            quirks.append(note)
        pm = re.search(r"\(\s*:predicates\s*\)", body)
        if pm:
            body = body[: pm.start()] + body[pm.end():]
            quirks.append("an empty (:predicates)")
        if needed or silent:
            add = " ".join(needed + silent)
            if m:
                body = body[: m.end() - 1] + " " + add + body[m.end() - 1:]
            else:
                dm = re.search(r"\(\s*domain\s+[^\s()]+\s*\)", body)
                if dm:
                    body = body[: dm.end()] + " (:requirements " + add + ")" + body[dm.end():]
        if needed:
            quirks.insert(0, ("requirements used but not declared: " if m else "no :requirements; inferred: ")
                          + " ".join(needed))
    if not quirks:
        return body  # the text, or with what needs no warning rewritten
    _warn_once(source, "; ".join(quirks))
    return body


_SECTION = re.compile(r"\(\s*:(requirements|types|constants|predicates|functions|action|derived)\b")
_RANK = {"requirements": 1, "types": 2, "constants": 3, "predicates": 4, "functions": 5, "action": 6, "derived": 6}


def _reorder_sections(text: str) -> tuple[str, str]:
    """The domain's declarations in the order the grammar wants (requirements, types, constants,
    predicates, functions, then actions), as Fast Downward and VAL read them in any order; a note for
    the warning when they were not ("" and the text unchanged otherwise, the common case)."""
    found = [(m.start(), m.group(1)) for m in _SECTION.finditer(text)]
    ranks = [_RANK[k] for _, k in found]
    if all(a <= b for a, b in zip(ranks, ranks[1:])):
        return text, ""
    decls = [(start, _section_end(text, start) + 1, kind) for start, kind in found if _RANK[kind] < 6]
    first_struct = min((start for start, kind in found if _RANK[kind] == 6), default=None)
    rest, last = [], 0
    for start, end, _ in decls:
        rest.append(text[last:start])
        last = end
    rest.append(text[last:])
    body = "".join(rest)
    moved = " ".join(text[a:b] for a, b, _ in sorted(decls, key=lambda d: _RANK[d[2]]))
    # put them where the first action was (now shifted by what was cut before it), else before the end
    cut_before = sum(b - a for a, b, _ in decls if first_struct is not None and a < first_struct)
    at = (first_struct - cut_before) if first_struct is not None else body.rstrip().rfind(")")
    order = " ".join(":" + k for _, k in found if _RANK[k] < 6)
    return body[:at] + moved + "\n" + body[at:], f"sections in a non-standard order ({order})"


def _complete_actions(text: str) -> str:
    """Every action with a ``:precondition`` and an ``:effect``: pddl 0.5.1 fails on an action without
    one ("'NoneType' object is not subscriptable"), which PDDL allows (no precondition, no effect)."""
    out = []
    last = 0
    for m in re.finditer(r"\(\s*:action\b", text):
        end = _section_end(text, m.start())
        section = text[m.start(): end]
        has_pre = re.search(r":precondition\b", section) is not None
        has_eff = re.search(r":effect\b", section) is not None
        if has_pre and has_eff:
            continue
        pm = re.search(r":parameters\s*\(", section)
        if pm is None:
            continue  # a syntax error the parser names
        p_end = _section_end(section, pm.end() - 1) + 1
        add = ("" if has_pre else " :precondition (and)")
        if has_eff:
            section = section[:p_end] + add + section[p_end:]
        else:
            section = section[:p_end] + add + section[p_end:] + " :effect (and)"
        out.append(text[last: m.start()] + section)
        last = end
    if not out:
        return text
    return "".join(out) + text[last:]


def _clause_of(text: str, at: int) -> str:
    """Whether position ``at`` is in an ``effect``, a ``precondition`` or elsewhere (a derived rule)."""
    e, p, d = text.rfind(":effect", 0, at), text.rfind(":precondition", 0, at), text.rfind(":derived", 0, at)
    a = text.rfind(":action", 0, at)
    if e > max(p, d, a):
        return "effect"
    return "precondition" if p > max(d, a) else "other"


def _warn_once(source: str, quirks: str) -> None:
    """The one warning line per file (and process) naming the quirks accepted."""
    key = (source, quirks)
    if key not in _warned:
        _warned.add(key)
        log.warning("%s: accepted as planners read it: %s", source, quirks)


_UNDEFINED_CONSTANT = re.compile(r"Constant '([^']+)' not defined")


def _declare_constant(text: str, name: str) -> str:
    m = re.search(r"\(\s*:constants\b", text)
    if m:
        return text[: m.end()] + f" {name} " + text[m.end():]
    m = re.search(r"\(\s*:predicates\b", text)
    if m is None:
        m = re.search(r"\(\s*:(?:functions|action|derived)\b", text)
    if m is None:  # pragma: no cover - the parser found the constant in some section
        return text
    return text[: m.start()] + f"(:constants {name}) " + text[m.start():]


def _fix_types(tokens: list[str]) -> tuple[str, list[str]]:
    """A (:types ...) list without ``object`` declared as a type and with each type declared once (a type
    declared under ``object`` and under another type is read under the other one, as VAL reads it);
    the notes name what was changed ([] for a list that needed nothing)."""
    pairs: list[tuple[str, str | None]] = []
    pending: list[str] = []
    k = 0
    while k < len(tokens):
        t = tokens[k]
        if t == "-" and k + 1 < len(tokens):
            pairs += [(n, tokens[k + 1]) for n in pending]
            pending = []
            k += 2
            continue
        pending.append(t)
        k += 1
    pairs += [(n, None) for n in pending]
    notes = []
    if any(n == "object" for n, _ in pairs):
        notes.append("'object' listed among the types (it is the root type)")
        pairs = [(n, p) for n, p in pairs if n != "object"]
    parents: dict[str, list[str | None]] = {}
    for n, p in pairs:
        parents.setdefault(n, [])
        if p not in parents[n]:
            parents[n].append(p)
    for n, ps in parents.items():
        if len(ps) > 1:
            real = [p for p in ps if p not in (None, "object")]
            keep = real[0] if real else None
            notes.append(f"type {n!r} declared more than once ({', '.join('- ' + (p or 'object') for p in ps)}): "
                         f"read as - {keep or 'object'}")
            parents[n] = [keep]
    if not notes:
        return " ".join(tokens), []
    typed = [f"{n} - {ps[0]}" for n, ps in parents.items() if ps[0] not in (None, "object")]
    roots = [n for n, ps in parents.items() if ps[0] in (None, "object")]
    return " ".join(typed + roots), notes  # untyped names last: the grammar would give them the next type


def _section_end(text: str, start: int) -> int:
    """The index of the ')' closing the section that opens at ``start``."""
    depth = 0
    for j in range(start, len(text)):
        c = text[j]
        if c == "(":
            depth += 1
        elif c == ")":
            depth -= 1
            if depth == 0:
                return j
    return len(text)


def _unbalanced_line(lines: list[str], starts: list[int], deeper: bool) -> int | None:
    """The line with a missing (``deeper``) or an extra ')', judged by indentation: the first line that
    starts deeper (shallower) than the last earlier line of the same indentation, its sibling in a file
    indented as PDDL usually is, is preceded by the culprit: the last non-blank line before it."""
    seen: dict[int, int] = {}  # indentation -> depth at the start of the last line so indented
    last = None
    for j, line in enumerate(lines):
        if not line.strip():
            continue
        indent = len(line) - len(line.lstrip())
        body = line.lstrip()
        depth = starts[j] - (len(body) - len(body.lstrip(")")))  # a line of closing parens closes first
        for k in [k for k in seen if k > indent]:
            del seen[k]
        if indent in seen and last is not None and (depth > seen[indent] if deeper else depth < seen[indent]):
            return last + 1
        seen[indent] = depth
        last = j
    return None


def _is_cost(f) -> bool:
    """An :action-costs term: ``(increase (total-cost) n)`` in an effect, ``(= (total-cost) n)`` in :init."""
    name = type(f).__name__
    if name not in ("Increase", "EqualTo"):
        return False
    ops = getattr(f, "operands", None) or ()
    head = ops[0] if ops else None
    return type(head).__name__ == "NumericFunction" and str(getattr(head, "name", "")).lower() == "total-cost"


def _parse_error(exc: Exception, source: str) -> InputError:
    line = getattr(exc, "line", None)
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return InputError(f"PDDL syntax error: {first}", source=source, line=line)


def _cached(parser_cls):
    """A `pddl` parser whose LALR tables come from lark's grammar cache: building them costs about
    0.1-0.3 s per parser, loading them a few ms. The cache file is keyed by lark's hash of the grammar
    (a stale or foreign file is ignored and rewritten); where it cannot be written, the parser is built
    as `pddl` builds it."""
    from lark import Lark, Transformer
    from pddl.parser import GRAMMAR_FILE, PARSERS_DIRECTORY

    _patch_object_type()

    folder = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "inverseprompt"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        import lark
        import pddl

        where = hashlib.sha256(str(PARSERS_DIRECTORY).encode()).hexdigest()[:8]  # lark hashes the import path too
        tag = f"{parser_cls.__name__}-pddl{pddl.__version__}-lark{lark.__version__}-py{sys.version_info[0]}{sys.version_info[1]}-{where}"
        cache: str | bool = str(folder / f"lark-{tag}.pickle")
    except OSError:
        cache = False
    p = parser_cls.__new__(parser_cls)
    Transformer.__init__(p)
    p._transformer = p.transformer_cls()
    if hasattr(p._transformer, "_domain_transformer"):
        # pddl 0.5.1 reads a quantified goal with the problem transformer, which lacks the rules of its
        # variable list (typed_list_variable, type_def): they are the domain transformer's
        t = p._transformer
        for rule in ("typed_list_variable", "type_def"):
            if not hasattr(t, rule):
                setattr(t, rule, (lambda r: lambda args: getattr(t._domain_transformer, r)(args))(rule))
    p._parser = Lark(GRAMMAR_FILE.read_text(), parser="lalr", import_paths=[PARSERS_DIRECTORY],
                     start=p.start_symbol, transformer=p._transformer, cache=cache)
    return p


def _patch_object_type() -> None:
    """pddl 0.5.1 rejects ``?x - object`` once ``:types`` declares a type not under ``object`` explicitly
    ("types ['object'] ... are not in available types"): the root type is always available."""
    from pddl import _validation

    orig = _validation.Types._get_all_types
    if getattr(orig, "_ip_patched", False):
        return

    def all_types(self):
        return orig(self) | {"object"}

    all_types._ip_patched = True  # type: ignore[attr-defined]
    _validation.Types._get_all_types = all_types


@functools.cache
def _domain_parser():
    from pddl.parser.domain import DomainParser

    return _cached(DomainParser)


def _parse_with(parser, text: str):
    """Parse with a reused `pddl` parser, starting from a clean transformer.

    The `pddl` transformers keep per-file state (types, constants, requirements) across calls: a
    syntax error leaves it half set, so every later parse fails with "parser is in an unexpected
    state", and a file without ``:constants`` would see the previous file's constants. The parser also
    leaves ``sys.tracebacklimit`` at 0 after an error.
    """
    parser._transformer.__init__()
    inner = getattr(parser._transformer, "_domain_transformer", None)
    if inner is not None:  # a problem: its goal is read by a domain transformer that knows no requirements
        inner._extended_requirements = _all_requirements()
    limit = getattr(sys, "tracebacklimit", None)
    try:
        return parser(text)
    finally:
        if limit is None:
            if hasattr(sys, "tracebacklimit"):
                del sys.tracebacklimit
        else:
            sys.tracebacklimit = limit


@functools.cache
def _all_requirements() -> set:
    from pddl.requirements import Requirements

    return set(Requirements)


@functools.cache
def _problem_parser():
    from pddl.parser.problem import ProblemParser

    return _cached(ProblemParser)


def read_text(path: str | Path, what: str) -> str:
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{what} file not found", source=str(path)) from None
    except IsADirectoryError:
        raise InputError(f"{what} path is a directory, expected a file", source=str(path)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {what} file: {exc}", source=str(path)) from None


@dataclass(frozen=True)
class DomainModel:
    name: str
    types: dict[str, str | None]  # type -> parent type (None for a root)
    constants: dict[str, str]  # constant -> type
    predicates: dict[str, tuple[str, ...]]  # predicate -> argument types
    schemas: dict[str, Schema]  # in name order
    source: str = "<domain>"
    text: str = ""  # lower case, as parsed
    text_raw: str = field(default="", compare=False, repr=False)  # the file as read
    derived: dict[str, tuple[tuple[tuple[str, str], ...], Any]] = field(default_factory=dict)  # pred -> (params, body)
    has_costs: bool = False  # :action-costs: some action increases total-cost
    implicit_constants: tuple[str, ...] = ()  # named by actions, not declared: a problem must declare them

    @classmethod
    def load(cls, path: str | Path) -> "DomainModel":
        return cls.parse(read_text(path, "domain"), source=str(path))

    @classmethod
    def parse(cls, text: str, source: str = "<domain>") -> "DomainModel":
        _precheck(text, source)
        raw, text = text, text.lower()  # PDDL names are case-insensitive: LOAD-TRUCK is load-truck
        parsed_text = _normalize(text, source, "domain")
        implicit: list[str] = []  # constants the actions name without declaring them (the problems declare them)
        while True:
            try:
                d = _parse_with(_domain_parser(), parsed_text)
                break
            except Exception as exc:  # lark and pddl raise many kinds; all are syntax errors for us
                m = _UNDEFINED_CONSTANT.search(str(exc))
                if m is None or len(implicit) >= 100 or m.group(1).lower() in implicit:
                    raise _parse_error(exc, source) from None
                implicit.append(m.group(1).lower())
                parsed_text = _declare_constant(parsed_text, implicit[-1])
        if implicit:
            _warn_once(source, f"constants used but not declared: {', '.join(implicit)} (read as objects the "
                               "problem declares, as unified-planning reads them)")
        # The parser hands back sets, whose order changes with PYTHONHASHSEED: everything is ordered here
        # (predicates as the file declares them, the rest by name), so prompts, schemas and cache keys
        # are the same in every process.
        order = _declaration_order(text, ":predicates")
        types = {k: v for k, v in sorted((str(k).lower(), (str(v).lower() if v else None)) for k, v in dict(d.types).items())}
        constants = dict(sorted(
            (str(c.name).lower(), _type_of(c)) for c in d.constants
        ))
        preds = sorted(d.predicates, key=lambda p: (order.get(str(p.name).lower(), len(order)), str(p.name).lower()))
        predicates: dict[str, tuple[str, ...]] = {}
        for p in preds:
            predicates[str(p.name).lower()] = tuple(_type_of(t) for t in p.terms)
        derived: dict[str, tuple] = {}
        for dp in sorted(d.derived_predicates, key=lambda x: str(x.predicate.name)):
            head = dp.predicate
            hname = str(head.name).lower()
            where = f"{source}: derived predicate {hname}"
            params = tuple(("?" + str(v.name).lower(), _type_of(v)) for v in head.terms)
            body = _lift(dp.condition, where)
            if hname in derived:  # several rules for one predicate: their disjunction
                old_params, old_body = derived[hname]
                rename = {v: ov for (v, _), (ov, _) in zip(params, old_params)}
                body = _rename_lifted(body, rename)
                derived[hname] = (old_params, ("or", (old_body, body)))
            else:
                derived[hname] = (params, body)
        schemas: dict[str, Schema] = {}
        has_costs = False
        for a in sorted(d.actions, key=lambda a: str(a.name)):
            where = f"{source}: action {a.name}"
            params = tuple(("?" + str(v.name).lower(), _type_of(v)) for v in a.parameters)
            pre_pos, pre_neg, eq, rest = _split_precondition(a.precondition, where + " precondition")
            add, delete, effects, cost = _lift_effect(a.effect, where + " effect")
            has_costs = has_costs or cost is not None
            schemas[str(a.name).lower()] = Schema(
                name=str(a.name).lower(),
                params=params,
                pre_pos=tuple(pre_pos),
                pre_neg=tuple(pre_neg),
                add=tuple(add),
                delete=tuple(delete),
                eq=tuple(eq),
                pre_rest=rest,
                effects=effects,
                cost=cost,
            )
        for c in implicit:
            constants.pop(c, None)  # not the domain's: typed by the problem that declares it
        model = cls(str(d.name).lower(), types, constants, predicates, schemas, source, text, raw, derived, has_costs,
                    tuple(implicit))
        for s in schemas.values():
            model.check_schema(s, f"{source}: action {s.name}")
        for hname, (params, body) in derived.items():
            model._check_formula(body, {v for v, _ in params}, f"{source}: derived predicate {hname}")
        model.strata()  # refuses an unstratifiable program now, not at the first problem
        return model

    # ---- derived predicates
    @functools.cached_property
    def _strata(self) -> tuple[tuple[str, ...], ...]:
        return _stratify(self.derived, self.source)

    def strata(self) -> tuple[tuple[str, ...], ...]:
        """The derived predicates in strata: each depends positively on its own and lower strata and
        negatively only on lower ones. InputError (one line) when no such order exists."""
        return self._strata

    # ---- typing
    def is_subtype(self, t: str, required: str) -> bool:
        if required == "object":
            return True
        if required.startswith("(either "):
            return any(self.is_subtype(t, r) for r in required[8:-1].split())
        if t.startswith("(either "):
            return all(self.is_subtype(x, required) for x in t[8:-1].split())
        seen = set()
        cur: str | None = t
        while cur is not None and cur not in seen:
            if cur == required:
                return True
            seen.add(cur)
            cur = self.types.get(cur)
        return False

    def _check_literal(self, pred: str, terms: Sequence[str], variables: set[str], where: str) -> None:
        if pred not in self.predicates:
            raise InputError(f"{where}: unknown predicate {pred!r}")
        if len(terms) != len(self.predicates[pred]):
            raise InputError(
                f"{where}: predicate {pred!r} takes {len(self.predicates[pred])} "
                f"arguments, got {len(terms)}"
            )
        for t in terms:
            self._check_term(t, variables, where)

    def _check_term(self, t: str, variables: set[str], where: str) -> None:
        if t.startswith("?") and t not in variables:
            raise InputError(f"{where}: unbound variable {t}")
        if not t.startswith("?") and t not in self.constants and t not in self.implicit_constants:
            raise InputError(f"{where}: unknown constant {t!r}")

    def _check_formula(self, f, variables: set[str], where: str) -> None:
        op = f[0]
        if op == "atom":
            self._check_literal(f[1], f[2], variables, where)
        elif op == "=":
            self._check_term(f[1], variables, where)
            self._check_term(f[2], variables, where)
        elif op == "not":
            self._check_formula(f[1], variables, where)
        elif op in ("and", "or"):
            for x in f[1]:
                self._check_formula(x, variables, where)
        elif op == "imply":
            self._check_formula(f[1], variables, where)
            self._check_formula(f[2], variables, where)
        elif op in ("forall", "exists"):
            self._check_formula(f[2], variables | {v for v, _ in f[1]}, where)

    def check_schema(self, s: Schema, where: str) -> None:
        """Every literal names a declared predicate with the right arity and known terms; no effect
        changes a derived predicate."""
        variables = {v for v, _ in s.params}
        for group in (s.pre_pos, s.pre_neg, s.add, s.delete):
            for pred, terms in group:
                self._check_literal(pred, terms, variables, where)
        for _, t1, t2 in s.eq:
            self._check_term(t1, variables, where)
            self._check_term(t2, variables, where)
        if s.pre_rest is not None:
            self._check_formula(s.pre_rest, variables, where)
        for e in s.effects:
            inner = variables | {v for v, _ in e.variables}
            if e.condition is not None:
                self._check_formula(e.condition, inner, where)
            for pred, terms in (*e.add, *e.delete):
                self._check_literal(pred, terms, inner, where)
        if self.derived:
            for pred, _ in (*s.add, *s.delete, *(lit for e in s.effects for lit in (*e.add, *e.delete))):
                if pred in self.derived:
                    raise InputError(f"{where}: an effect changes the derived predicate {pred!r}")

    def schema_from_spec(
        self,
        name: str,
        parameters: Sequence[tuple[str, str]],
        precondition: Sequence[str] = (),
        add: Sequence[str] = (),
        delete: Sequence[str] = (),
        where: str = "",
    ) -> Schema:
        """Build a (virtual) schema from literal strings such as ``"(contain ?p ?i)"`` / ``"(not (x ?i))"``."""

        def lits(items: Sequence[str], allow_neg: bool) -> tuple[list[Literal_], list[Literal_]]:
            pos, neg = [], []
            for item in items:
                s = item.strip()
                m = re.fullmatch(r"\(\s*not\s+(\(.*\))\s*\)", s, flags=re.I)
                if m:
                    if not allow_neg:
                        raise InputError(f"{where}: negative literal not allowed here: {item!r}")
                    neg.append(parse_atom(m.group(1)))
                else:
                    pos.append(parse_atom(s))
            return pos, neg

        params = tuple(("?" + v.lstrip("?").lower(), t.lower()) for v, t in parameters)
        pre_pos, pre_neg = lits(precondition, True)
        s = Schema(
            name=name.lower(),
            params=params,
            pre_pos=tuple(pre_pos),
            pre_neg=tuple(pre_neg),
            add=tuple(lits(add, False)[0]),
            delete=tuple(lits(delete, False)[0]),
            virtual=True,
        )
        self.check_schema(s, where or f"virtual action {name}")
        return s


def _declaration_order(text: str, section: str) -> dict[str, int]:
    """Names in the order a section such as ``(:predicates (a ?x) (b))`` declares them."""
    low = text.lower()
    i = low.find("(" + section)
    if i < 0:
        return {}
    depth, j = 0, i
    while j < len(low):
        depth += {"(": 1, ")": -1}.get(low[j], 0)
        if depth == 0:
            break
        j += 1
    names = re.findall(r"\(\s*([^\s()?]+)", low[i + 1 + len(section) : j])
    return {n: k for k, n in enumerate(dict.fromkeys(names))}


def _declaration_order_flat(text: str, section: str) -> dict[str, int]:
    """Names in the order a flat section such as ``(:objects a b - t c)`` lists them."""
    low = text.lower()
    i = low.find("(" + section)
    if i < 0:
        return {}
    j = low.find(")", i)
    names = [t for t in _TOKEN.findall(low[i + 1 + len(section): j if j > 0 else len(low)]) if t != "-"]
    return {n: k for k, n in enumerate(dict.fromkeys(names))}


def _type_of(term) -> str:
    """A term's type: its name, ``object`` when untyped, ``(either a b)`` for an either-type."""
    tags = sorted(str(t).lower() for t in (getattr(term, "type_tags", None) or ()))
    if len(tags) > 1:
        return "(either " + " ".join(tags) + ")"
    return tags[0] if tags else "object"


def _rename_lifted(f, rename: dict[str, str]):
    op = f[0]
    if op == "atom":
        return ("atom", f[1], tuple(rename.get(t, t) for t in f[2]))
    if op == "=":
        return ("=", rename.get(f[1], f[1]), rename.get(f[2], f[2]))
    if op == "not":
        return ("not", _rename_lifted(f[1], rename))
    if op in ("and", "or"):
        return (op, tuple(_rename_lifted(x, rename) for x in f[1]))
    if op == "imply":
        return ("imply", _rename_lifted(f[1], rename), _rename_lifted(f[2], rename))
    inner = {k: v for k, v in rename.items() if k not in {v_ for v_, _ in f[1]}}
    return (op, f[1], _rename_lifted(f[2], inner))


def _stratify(derived: dict[str, tuple], source: str) -> tuple[tuple[str, ...], ...]:
    """Strata of the derived predicates (the standard algorithm: a predicate's stratum is at least that
    of every derived predicate its rule uses, and above that of every one it uses negatively)."""
    if not derived:
        return ()
    deps = {h: logic.lifted_predicates(body) for h, (_, body) in derived.items()}
    level = {h: 0 for h in derived}
    n = len(derived)
    changed = True
    while changed:
        changed = False
        for h, uses in deps.items():
            for p, negated in uses:
                if p not in derived:
                    continue
                need = level[p] + 1 if negated else level[p]
                if need > level[h]:
                    if need > n:
                        raise InputError(f"derived predicate {h!r} depends negatively on itself (through "
                                         f"{p!r}): the derived predicates are not stratifiable", source=source)
                    level[h] = need
                    changed = True
    top = max(level.values())
    return tuple(tuple(sorted(h for h in derived if level[h] == k)) for k in range(top + 1) if any(
        level[h] == k for h in derived))


# --------------------------------------------------------------------------------------------- problem
@dataclass(frozen=True)
class ProblemModel:
    name: str
    domain_name: str
    objects: dict[str, str]  # object -> type (problem objects only)
    init: State
    goal_pos: tuple[Atom, ...]
    goal_neg: tuple[Atom, ...]
    source: str = "<problem>"
    goal_rest: Any = None  # the goal's non-literal conjuncts, one lifted formula (None: literals only)
    numeric: dict[str, float] = field(default_factory=dict)  # (= (f a b) 5) of :init, as "(f a b)" -> 5
    metric: str | None = None  # "minimize (total-cost)" as written, or None

    @classmethod
    def load(cls, path: str | Path) -> "ProblemModel":
        return cls.parse(read_text(path, "problem"), source=str(path))

    @classmethod
    def parse(cls, text: str, source: str = "<problem>") -> "ProblemModel":
        _precheck(text, source)
        text = text.lower()
        try:
            p = _parse_with(_problem_parser(), _normalize(text, source, "problem"))
        except Exception as exc:
            raise _parse_error(exc, source) from None
        # objects in the order the file declares them (the parser's set order changes with PYTHONHASHSEED)
        order = _declaration_order_flat(text, ":objects")
        objects = {str(o.name).lower(): (str(o.type_tag).lower() if o.type_tag else "object")
                   for o in sorted(p.objects, key=lambda o: (order.get(str(o.name).lower(), len(order)), str(o.name)))}
        numeric: dict[str, float] = {}
        facts = []
        for f in p.init or ():
            if type(f).__name__ == "EqualTo" and hasattr(f, "operands"):  # (= (f a b) 5)
                head, value = f.operands
                v = getattr(value, "value", None)
                if type(head).__name__ != "NumericFunction" or v is None:
                    raise InputError(f"{source}: :init: unsupported numeric fact {_clip(str(f))}")
                numeric[atom(str(head.name), *(str(getattr(t, 'name', t)).lower() for t in head.terms))] = (
                    int(v) if float(v).is_integer() else float(v))
            else:
                facts.append(f)
        init_pos, init_neg = _literals(And(*facts) if facts else None, f"{source}: :init")
        if init_neg:
            raise InputError(f"{source}: :init may not hold negative literals")
        gpos, gneg, geq, grest = _split_precondition(p.goal, f"{source}: :goal")
        if geq:
            eqs = tuple(("=", a, b) if positive else ("not", ("=", a, b)) for positive, a, b in geq)
            grest = ("and", eqs + ((grest,) if grest is not None else ())) if (grest is not None or len(eqs) > 1) else eqs[0]
        # keep the goal in the order the file writes it: reports and feedback scan it in that order
        order = _goal_order(text)
        g_pos = [atom(n, *a) for n, a in gpos]
        g_neg = [atom(n, *a) for n, a in gneg]
        g_pos.sort(key=lambda a: order.get(a, len(order)))
        g_neg.sort(key=lambda a: order.get(a, len(order)))
        metric = None
        if getattr(p, "metric", None) is not None:
            metric = " ".join(str(p.metric).split())
        return cls(
            name=str(p.name).lower(),
            domain_name=str(p.domain_name).lower(),
            objects=objects,
            init=frozenset(atom(n, *a) for n, a in init_pos),
            goal_pos=tuple(g_pos),
            goal_neg=tuple(g_neg),
            source=source,
            goal_rest=grest,
            numeric=numeric,
            metric=metric,
        )


def _goal_order(text: str) -> dict[Atom, int]:
    low = text.lower()
    i = low.find("(:goal")
    if i < 0:
        return {}
    order: dict[Atom, int] = {}
    for m in re.finditer(r"\((?!\s*(?:and|not|:goal)\b)([^()]+)\)", low[i:]):
        a = atom(*_TOKEN.findall(m.group(1)))
        order.setdefault(a, len(order))
    return order


# ------------------------------------------------------------------------------------------------ task
class Axioms:
    """The ground derived predicates of a task, stratified; `closure` recomputes them for a state."""

    def __init__(self, strata: list[list[tuple[Atom, Any]]], heads: frozenset[Atom]) -> None:
        self.strata = strata  # per stratum: (head atom, ground body)
        self.heads = heads  # every ground derived atom

    def closure(self, state: Iterable[Atom]) -> State:
        """``state`` without its derived atoms, then every derived atom whose rule holds, stratum by
        stratum, each to a fixpoint."""
        s = set(state)
        s -= self.heads
        for rules in self.strata:
            pending = list(rules)
            while pending:
                rest = []
                for head, body in pending:
                    if head in s:
                        continue
                    if logic.holds(body, s):
                        s.add(head)
                    else:
                        rest.append((head, body))
                if len(rest) == len(pending):
                    break
                pending = rest
        return frozenset(s)


class Task:
    """A domain with a problem: grounding, checking and applying actions, goals."""

    def __init__(self, domain: DomainModel, problem: ProblemModel, virtual: Iterable[Schema] = ()) -> None:
        if problem.domain_name != domain.name:
            raise InputError(
                f"problem is for domain {problem.domain_name!r}, but the domain file defines {domain.name!r}",
                source=problem.source,
            )
        self.domain = domain
        self.problem = problem
        self.virtual = {s.name: s for s in virtual}
        self.objects: dict[str, str] = {**domain.constants, **problem.objects}
        self._pools: dict[str, list[str]] = {}
        for c in domain.implicit_constants:
            if c not in problem.objects:
                raise InputError(f"the domain names {c!r}, which neither the domain's :constants nor the problem's "
                                 f":objects declare", source=problem.source)
        for obj, typ in problem.objects.items():
            if typ != "object" and typ not in domain.types:
                raise InputError(f"object {obj!r} has undeclared type {typ!r}", source=problem.source)
        for a in sorted(problem.init):
            self.check_atom(a, where=f"{problem.source}: :init")
        for a in problem.goal_pos + problem.goal_neg:
            self.check_atom(a, where=f"{problem.source}: :goal")
        if problem.goal_rest is not None:
            self._check_goal_formula(problem.goal_rest, set(), f"{problem.source}: :goal")
        self.axioms: Axioms | None = self._ground_axioms() if domain.derived else None
        init = problem.init
        if self.axioms is not None:
            init = self.axioms.closure(init)  # derived atoms written in :init are recomputed, as planners do
        self.init: State = init
        self.goal_pos = frozenset(problem.goal_pos)
        self.goal_neg = frozenset(problem.goal_neg)
        self.goal_formula = None  # the goal beyond its literals (static atoms decided), None: literals only
        if problem.goal_rest is not None:
            g = logic.ground(problem.goal_rest, {}, self.objects_of, self.fixed)
            if g is False:
                g = logic.ground(problem.goal_rest, {}, self.objects_of)
            self.goal_formula = None if g is True else g
        self.has_costs = domain.has_costs

    @classmethod
    def load(cls, domain_path: str | Path, problem_path: str | Path, virtual: Iterable[Schema] = ()) -> "Task":
        return cls(DomainModel.load(domain_path), ProblemModel.load(problem_path), virtual)

    def fixed(self, a: Atom) -> bool | None:
        """The truth of ``a`` if no action can change it (a static predicate: as in :init), else None."""
        sp = a.find(" ")
        return (a in self.problem.init) if (a[1:sp] if sp > 0 else a[1:-1]) in self.static_predicates else None

    # ---- checking names
    def objects_of(self, typ: str) -> list[str]:
        pool = self._pools.get(typ)
        if pool is None:
            pool = self._pools[typ] = sorted(o for o, t in self.objects.items() if self.domain.is_subtype(t, typ))
        return pool

    def check_atom(self, text: str, where: str = "atom") -> Atom:
        """Canonical form of a ground atom after checking predicate, arity, objects and types."""
        name, args = parse_atom(text)
        types = self.domain.predicates.get(name)
        if types is None:
            raise InputError(f"{where}: unknown predicate {name!r} in {text.strip()}")
        if len(args) != len(types):
            raise InputError(f"{where}: {name} takes {len(types)} arguments, got {len(args)} in {text.strip()}")
        for a, t in zip(args, types):
            self._check_object(a, t, where, text)
        return atom(name, *args)

    def _check_goal_formula(self, f, variables: set[str], where: str) -> None:
        op = f[0]
        if op == "atom":
            if any(t.startswith("?") for t in f[2]):
                types = self.domain.predicates.get(f[1])
                if types is None:
                    raise InputError(f"{where}: unknown predicate {f[1]!r}")
                if len(types) != len(f[2]):
                    raise InputError(f"{where}: {f[1]} takes {len(types)} arguments, got {len(f[2])}")
                for t, typ in zip(f[2], types):
                    if t.startswith("?"):
                        if t not in variables:
                            raise InputError(f"{where}: unbound variable {t}")
                    else:
                        self._check_object(t, typ, where, logic.render_lifted(f))
            else:
                self.check_atom(logic.render_lifted(f), where)
        elif op == "=":
            for t in f[1:]:
                if not t.startswith("?") and t not in self.objects:
                    raise InputError(f"{where}: unknown object {t!r}")
        elif op == "not":
            self._check_goal_formula(f[1], variables, where)
        elif op in ("and", "or"):
            for x in f[1]:
                self._check_goal_formula(x, variables, where)
        elif op == "imply":
            self._check_goal_formula(f[1], variables, where)
            self._check_goal_formula(f[2], variables, where)
        else:
            self._check_goal_formula(f[2], variables | {v for v, _ in f[1]}, where)

    def _check_object(self, obj: str, typ: str, where: str, text: str) -> None:
        if obj not in self.objects:
            raise InputError(f"{where}: unknown object {obj!r} in {text.strip()}")
        if not self.domain.is_subtype(self.objects[obj], typ):
            raise InputError(f"{where}: {obj!r} is a {self.objects[obj]}, expected a {typ} in {text.strip()}")

    def schema(self, name: str) -> Schema | None:
        return self.domain.schemas.get(name) or self.virtual.get(name)

    def ground(self, name: str, args: Sequence[str], where: str = "action") -> GroundAction:
        """The ground action ``(name args)``; unknown names, wrong arity or types raise InputError."""
        name = name.lower()
        args = tuple(a.lower() for a in args)
        return self._ground_checked(name, args, where)

    @functools.lru_cache(maxsize=65536)
    def _ground_checked(self, name: str, args: tuple[str, ...], where: str) -> GroundAction:
        s = self.schema(name)
        text = atom(name, *args)
        if s is None:
            known = ", ".join(sorted(self.domain.schemas))
            raise InputError(f"{where}: unknown action {name!r} in {text} (known: {known})")
        if len(args) != s.arity:
            raise InputError(f"{where}: {name} takes {s.arity} arguments {s.signature()}, got {len(args)} in {text}")
        for a, (_, t) in zip(args, s.params):
            self._check_object(a, t, where, text)
        return s.ground(args, self)

    def parse_action(self, text: str, where: str = "action") -> GroundAction:
        name, args = parse_atom(text)
        return self.ground(name, args, where)

    # ---- costs
    def cost_of(self, cost, binding: dict[str, str]):
        """The value of a schema's ``cost`` under ``binding``: a number, a function term looked up in the
        problem's :init (a term without a value costs 0, as in unified-planning's default), a sum."""
        if isinstance(cost, (int, float)):
            return cost
        if cost[0] == "sum":
            return sum(self.cost_of(c, binding) for c in cost[1])
        _, fname, terms = cost
        return self.problem.numeric.get(atom(fname, *(binding.get(t, t) for t in terms)), 0)

    def plan_cost(self, plan: Sequence[GroundAction]) -> tuple[float | int, str]:
        """``(total cost, cost kind)``: with :action-costs the sum of the actions' costs
        (``"action-costs"``), otherwise the number of actions (``"unit"``)."""
        if not self.has_costs:
            return len(plan), "unit"
        return sum(ga.cost or 0 for ga in plan), "action-costs"

    # ---- semantics
    def unsatisfied_goals(self, state: State) -> list[str]:
        """Goal atoms the state violates, in the problem's goal order; negative ones as ``(not ...)``;
        then the false parts of the goal formula (`GroundAction.unsatisfied`'s texts)."""
        missing = [a for a in self.problem.goal_pos if a not in state]
        extra = [f"(not {a})" for a in self.problem.goal_neg if a in state]
        if self.goal_formula is None:
            return missing + extra
        return missing + extra + [f.text for f in logic.failures(self.goal_formula, state)]

    def goal_failures(self, state: State) -> list["logic.Failure"]:
        out = [logic.Failure("missing", a, a) for a in self.problem.goal_pos if a not in state]
        out += [logic.Failure("present", f"(not {a})", a) for a in self.problem.goal_neg if a in state]
        if self.goal_formula is not None:
            out += logic.failures(self.goal_formula, state)
        return out

    def goal_list(self) -> list[str]:
        """The goal as prompts write it: positive atoms, then ``(not atom)`` for the negative ones, then
        the goal formula's conjuncts as PDDL text."""
        out = list(self.problem.goal_pos) + [f"(not {a})" for a in self.problem.goal_neg]
        if self.goal_formula is not None:
            g = self.goal_formula
            out += [logic.render(x) for x in (g[1] if g[0] == "and" else (g,))]
        return out

    def is_goal(self, state: State) -> bool:
        return self.goal_pos <= state and not (self.goal_neg & state) and (
            self.goal_formula is None or logic.holds(self.goal_formula, state))

    def grounding_size(self) -> int:
        """How many type-correct ground actions there are (an upper bound of `ground_actions`)."""
        total = 0
        for s in self.domain.schemas.values():
            k = 1
            for _, t in s.params:
                k *= len(self.objects_of(t))
            total += k
        return total

    @functools.cached_property
    def static_predicates(self) -> frozenset[str]:
        """Predicates no action changes (and not derived): their atoms are those of :init forever."""
        changed = set(self.domain.derived)
        for s in self.domain.schemas.values():
            changed |= {p for p, _ in (*s.add, *s.delete)}
            for e in s.effects:
                changed |= {p for p, _ in (*e.add, *e.delete)}
        return frozenset(set(self.domain.predicates) - changed)

    @functools.cached_property
    def ground_actions(self) -> tuple[GroundAction, ...]:
        """Every ground action of the domain (not the virtual ones) that static facts do not rule out, in
        a stable order (parameters in declared order, objects sorted). As planners ground: an action
        whose static precondition literal (a predicate no action changes) or top-level (in)equality is
        false in :init, or whose precondition formula is false on static facts alone, can never apply and
        is left out. (`ground` still builds any action on request, with its full precondition.)"""
        out = []
        for s in self.domain.schemas.values():
            for args in self._bindings(s):
                ga = s.ground(args, self, prune=True)
                if ga is not None:
                    out.append(ga)
        return tuple(out)

    def _bindings(self, s: Schema) -> Iterator[tuple[str, ...]]:
        statics, init = self.static_predicates, self.problem.init
        order = [v for v, _ in s.params]
        index = {v: i for i, v in enumerate(order)}
        pools = [self.objects_of(t) for _, t in s.params]
        checks: list[list] = [[] for _ in order]  # per parameter: constraints complete once it is bound
        narrow: list[list] = [[] for _ in order]  # per parameter: static positive literals to narrow it by

        def last(terms) -> int:
            return max((index[t] for t in terms if t in index), default=-1)

        for positive, lits in ((True, s.pre_pos), (False, s.pre_neg)):
            for p, terms in lits:
                if p not in statics:
                    continue
                k = last(terms)
                if k < 0:
                    if (atom(p, *terms) in init) != positive:
                        return
                    continue
                checks[k].append(("lit", positive, p, terms))
                if positive and terms.count(order[k]) == 1:
                    narrow[k].append((p, terms))
        for positive, t1, t2 in s.eq:
            k = last((t1, t2))
            if k < 0:
                if (t1 == t2) != positive:
                    return
                continue
            checks[k].append(("eq", positive, t1, t2))
        n = len(order)
        binding: dict[str, str] = {}

        def candidates(k: int):
            pool = pools[k]
            v = order[k]
            for p, terms in narrow[k]:
                pos = terms.index(v)
                key = tuple(binding.get(t, t) for j, t in enumerate(terms) if j != pos)
                allowed = self._static_index(p, pos).get(key, ())
                pool = [o for o in pool if o in allowed]
            return pool

        def ok(k: int) -> bool:
            for c in checks[k]:
                if c[0] == "lit":
                    if (atom(c[2], *(binding.get(t, t) for t in c[3])) in init) != c[1]:
                        return False
                elif (binding.get(c[2], c[2]) == binding.get(c[3], c[3])) != c[1]:
                    return False
            return True

        def rec(k: int):
            if k == n:
                yield tuple(binding[v] for v in order)
                return
            v = order[k]
            for o in (candidates(k) if narrow[k] else pools[k]):
                binding[v] = o
                if ok(k):
                    yield from rec(k + 1)
            binding.pop(v, None)

        yield from rec(0)

    def _static_index(self, pred: str, pos: int) -> dict[tuple[str, ...], set[str]]:
        cache = self.__dict__.setdefault("_static_indexes", {})
        idx = cache.get((pred, pos))
        if idx is None:
            idx = {}
            head = f"({pred} "
            for a in self.problem.init:
                if a.startswith(head):
                    args = parse_atom(a)[1]
                    if len(args) > pos:
                        idx.setdefault(args[:pos] + args[pos + 1:], set()).add(args[pos])
            cache[(pred, pos)] = idx
        return idx

    def _ground_axioms(self) -> Axioms:
        strata = []
        heads: set[Atom] = set()
        for names in self.domain.strata():
            rules = []
            for h in names:
                params, body = self.domain.derived[h]
                for combo in product(*(self.objects_of(t) for _, t in params)):
                    b = {v: o for (v, _), o in zip(params, combo)}
                    g = logic.ground(body, b, self.objects_of, self.fixed)
                    if g is False:
                        continue
                    head = atom(h, *combo)
                    heads.add(head)
                    rules.append((head, ("and", ()) if g is True else g))
            strata.append(rules)
        return Axioms(strata, frozenset(heads))

    def successors(self, state: State) -> Iterator[tuple[GroundAction, State]]:
        for ga in self.ground_actions:
            if ga.applicable(state):
                yield ga, ga.apply(state)

    def simulate(self, plan: Sequence[GroundAction], state: State | None = None) -> "Trace":
        """Apply ``plan`` from ``state`` (default: the initial state), stopping at the first step whose
        preconditions do not hold. The one plan-simulation routine: the scorer, the external validator,
        ``ip-validate`` and the runtimes all go through it."""
        cur = self.init if state is None else state
        states = [cur]
        for i, ga in enumerate(plan):
            # `applicable`, inlined: the batch path
            if not (ga.pre_pos <= cur and not ga.pre_neg & cur) or (ga.pre is not None and not logic.holds(ga.pre, cur)):
                return Trace(tuple(states), i, tuple(ga.unsatisfied(cur)))
            cur = ga.apply(cur)
            states.append(cur)
        return Trace(tuple(states), None, ())

    def run(self, plan: Sequence[GroundAction], state: State | None = None) -> list[tuple[list[str], State]]:
        """Per step: unsatisfied preconditions and the state after (unchanged where the step fails);
        the list is as long as the steps tried. A view of `simulate`."""
        trace = self.simulate(plan, state)
        out: list[tuple[list[str], State]] = [([], s) for s in trace.states[1:]]
        if trace.first_failure is not None:
            out.append((list(trace.unsatisfied), trace.final))
        return out


@dataclass(frozen=True)
class Trace:
    """What `Task.simulate` found: ``states[0]`` is the start and ``states[i + 1]`` the state after step
    ``i``, for every step that applied; ``first_failure`` is the 0-based index of the first inapplicable
    step (None if all applied) and ``unsatisfied`` its violated preconditions."""

    states: tuple[State, ...]
    first_failure: int | None
    unsatisfied: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return self.first_failure is None

    @property
    def final(self) -> State:
        """The last state reached (before a failing step)."""
        return self.states[-1]

    def before(self, index: int) -> State | None:
        """The state in which step ``index`` starts, or None when an earlier step failed."""
        return self.states[index] if index < len(self.states) else None
