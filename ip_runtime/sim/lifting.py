"""The parser's formulas as lifted formulas: what `ip_runtime.sim.parse` hands back, read into the plain
tuples of `ip_runtime.sim.logic` and the fields of `Schema` (literals, (in)equalities, the rest of a
precondition, flattened ``forall``/``when`` effects, action costs).

The parser's nodes are read by their class name (``Predicate``, ``And``, ``Not``, ``Variable``,
``Constant``, ``ForallCondition`` ...), never imported: the `pddl` package stays inside
`ip_runtime.sim.parse`, the one file that knows its version and its bugs. (No class of `pddl` 0.5.1
subclasses the five named, so a class name decides as ``isinstance`` did.) Constructs outside the
classical fragment are refused here, in one line naming them.
"""

from __future__ import annotations

from ip_runtime.core.errors import InputError
from ip_runtime.sim.actions import LiftedEffect, Literal_
from ip_runtime.sim.atoms import clip

__all__ = ["lift", "split_precondition", "lift_effect", "literals", "is_cost", "type_of"]


def _is(f, kind: str) -> bool:
    """Whether ``f`` is the parser's node of class ``kind``."""
    return type(f).__name__ == kind


def _term(t) -> str:
    if _is(t, "Variable"):
        return "?" + str(t.name).lower()
    if _is(t, "Constant"):
        return str(t.name).lower()
    raise InputError(f"unsupported term {t!r}")  # pragma: no cover - the parser only yields these two


def _terms(pred) -> tuple[str, ...]:
    return tuple(_term(t) for t in pred.terms)


_NUMERIC = ("LesserThan", "LesserEqualThan", "GreaterThan", "GreaterEqualThan", "EqualTo", "Assign", "ScaleUp",
            "ScaleDown", "Increase", "Decrease")


def _numeric_refusal(f, where: str) -> InputError:
    return InputError(f"{where}: numeric fluents are not supported (only action costs, (increase (total-cost) "
                      f"...)): {clip(str(f))}")



def _vars(variables) -> tuple[tuple[str, str], ...]:
    """Quantified variables in name order (the parser hands back a set)."""
    return tuple(sorted(("?" + str(v.name).lower(), type_of(v)) for v in variables))


def lift(f, where: str):
    """A `pddl` formula as a lifted formula of `ip_runtime.sim.logic`."""
    name = type(f).__name__
    if _is(f, "Predicate"):
        return ("atom", str(f.name).lower(), _terms(f))
    if name == "EqualTo" and hasattr(f, "left"):  # object (in)equality, not the numeric one
        return ("=", _term(f.left), _term(f.right))
    if _is(f, "Not"):
        return ("not", lift(f.argument, where))
    if _is(f, "And"):
        return ("and", tuple(lift(x, where) for x in f.operands))
    if name == "Or":
        return ("or", tuple(lift(x, where) for x in f.operands))
    if name == "Imply":
        a, b = f.operands
        return ("imply", lift(a, where), lift(b, where))
    if name in ("ForallCondition", "ExistsCondition"):
        return ("forall" if name == "ForallCondition" else "exists", _vars(f.variables), lift(f.condition, where))
    if name in _NUMERIC:
        raise _numeric_refusal(f, where)
    raise InputError(f"{where}: unsupported construct {name}: {clip(str(f))}")


def split_precondition(formula, where: str):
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
        if _is(f, "And"):
            stack[0:0] = list(f.operands)
            continue
        g = lift(f, where)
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
    raise InputError(f"{where}: action costs must be a number or a function term, got {clip(str(amount))}")


def lift_effect(formula, where: str):
    """(unconditional add, unconditional delete, [LiftedEffect], cost) of an action's effect."""
    add: list[Literal_] = []
    delete: list[Literal_] = []
    effects: list[LiftedEffect] = []
    cost: list = []

    def walk(f, variables: tuple, cond: list) -> None:
        name = type(f).__name__
        if _is(f, "And"):
            for x in f.operands:
                walk(x, variables, cond)
            return
        if name == "Forall":
            walk(f.effect, variables + _vars(f.variables), cond)
            return
        if name == "When":
            walk(f.effect, variables, cond + [lift(f.condition, where)])
            return
        if name == "Or" and not f.operands:  # an empty effect, "()"
            return
        if is_cost(f):
            if variables or cond:
                raise InputError(f"{where}: action costs inside forall/when effects are not supported")
            cost.append(_cost_value(f, where))
            return
        if name in _NUMERIC:
            raise _numeric_refusal(f, where)
        if name == "OneOf":
            raise InputError(f"{where}: non-deterministic effects (oneof) are not supported: {clip(str(f))}")
        if _is(f, "Predicate"):
            lit, target = (str(f.name).lower(), _terms(f)), "add"
        elif _is(f, "Not") and _is(f.argument, "Predicate"):
            lit, target = (str(f.argument.name).lower(), _terms(f.argument)), "delete"
        else:
            raise InputError(f"{where}: unsupported effect {name}: {clip(str(f))}")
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


def literals(formula, where: str) -> tuple[list[Literal_], list[Literal_]]:
    """Split a conjunction of literals (``:init``), or a list of its conjuncts, into positive and negative
    literals."""
    if formula is None:
        return [], []
    parts = formula if isinstance(formula, list) else formula.operands if _is(formula, "And") else (formula,)
    pos: list[Literal_] = []
    neg: list[Literal_] = []
    for f in parts:
        if is_cost(f):
            continue
        if _is(f, "Predicate"):
            pos.append((str(f.name).lower(), _terms(f)))
        elif _is(f, "Not") and _is(f.argument, "Predicate"):
            neg.append((str(f.argument.name).lower(), _terms(f.argument)))
        elif _is(f, "And"):
            p, n = literals(f, where)
            pos += p
            neg += n
        else:
            raise InputError(f"{where}: only literals are allowed here, got {type(f).__name__}: {clip(str(f))}")
    return pos, neg



def is_cost(f) -> bool:
    """An :action-costs term: ``(increase (total-cost) n)`` in an effect, ``(= (total-cost) n)`` in :init."""
    name = type(f).__name__
    if name not in ("Increase", "EqualTo"):
        return False
    ops = getattr(f, "operands", None) or ()
    head = ops[0] if ops else None
    return type(head).__name__ == "NumericFunction" and str(getattr(head, "name", "")).lower() == "total-cost"


def type_of(term) -> str:
    """A term's type: its name, ``object`` when untyped, ``(either a b)`` for an either-type."""
    tags = sorted(str(t).lower() for t in (getattr(term, "type_tags", None) or ()))
    if len(tags) > 1:
        return "(either " + " ".join(tags) + ")"
    return tags[0] if tags else "object"
