"""The domain and the problem as this project holds them: `DomainModel` (types, constants, predicates,
lifted schemas, derived predicates in strata) and `ProblemModel` (objects, the initial state, the goal,
action-cost values), read from a file through `ip_runtime.sim.parse` and `ip_runtime.sim.lifting`,
checked name by name, and ordered as the file declares them (the parser hands back sets).
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

from ip_runtime.core.errors import InputError
from ip_runtime.sim import logic
from ip_runtime.sim.actions import Literal_, Schema
from ip_runtime.sim.atoms import TOKEN, Atom, State, atom, clip, parse_atom
from ip_runtime.sim.lifting import lift, lift_effect, literals, split_precondition, type_of
from ip_runtime.sim.parse import read_domain, read_problem

__all__ = ["DomainModel", "ProblemModel", "read_text"]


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
        d, implicit = read_domain(text, source)
        raw, text = text, text.lower()  # PDDL names are case-insensitive: LOAD-TRUCK is load-truck
        # The parser hands back sets, whose order changes with PYTHONHASHSEED: everything is ordered here
        # (predicates as the file declares them, the rest by name), so prompts, schemas and cache keys
        # are the same in every process.
        order = _declaration_order(text, ":predicates")
        types = {k: v for k, v in sorted((str(k).lower(), (str(v).lower() if v else None)) for k, v in dict(d.types).items())}
        constants = dict(sorted(
            (str(c.name).lower(), type_of(c)) for c in d.constants
        ))
        preds = sorted(d.predicates, key=lambda p: (order.get(str(p.name).lower(), len(order)), str(p.name).lower()))
        predicates: dict[str, tuple[str, ...]] = {}
        for p in preds:
            predicates[str(p.name).lower()] = tuple(type_of(t) for t in p.terms)
        derived: dict[str, tuple] = {}
        for dp in sorted(d.derived_predicates, key=lambda x: str(x.predicate.name)):
            head = dp.predicate
            hname = str(head.name).lower()
            where = f"{source}: derived predicate {hname}"
            params = tuple(("?" + str(v.name).lower(), type_of(v)) for v in head.terms)
            body = lift(dp.condition, where)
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
            params = tuple(("?" + str(v.name).lower(), type_of(v)) for v in a.parameters)
            pre_pos, pre_neg, eq, rest = split_precondition(a.precondition, where + " precondition")
            add, delete, effects, cost = lift_effect(a.effect, where + " effect")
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
        for node, bound, _ in logic.lifted_leaves(f):
            scope = variables | bound
            if node[0] == "atom":
                self._check_literal(node[1], node[2], scope, where)
            else:  # (= t1 t2)
                self._check_term(node[1], scope, where)
                self._check_term(node[2], scope, where)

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
    names = [t for t in TOKEN.findall(low[i + 1 + len(section): j if j > 0 else len(low)]) if t != "-"]
    return {n: k for k, n in enumerate(dict.fromkeys(names))}



def _rename_lifted(f, rename: dict[str, str]):
    """``f`` with its free variables renamed (a variable its own quantifiers bind keeps its name)."""

    def leaf(node, bound, _negated):
        r = {k: v for k, v in rename.items() if k not in bound} if bound else rename
        if node[0] == "atom":
            return ("atom", node[1], tuple(r.get(t, t) for t in node[2]))
        return ("=", r.get(node[1], node[1]), r.get(node[2], node[2]))

    return logic.map_lifted(f, leaf)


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
        p = read_problem(text, source)
        text = text.lower()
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
                    raise InputError(f"{source}: :init: unsupported numeric fact {clip(str(f))}")
                numeric[atom(str(head.name), *(str(getattr(t, 'name', t)).lower() for t in head.terms))] = (
                    int(v) if float(v).is_integer() else float(v))
            else:
                facts.append(f)
        init_pos, init_neg = literals(facts if facts else None, f"{source}: :init")
        if init_neg:
            raise InputError(f"{source}: :init may not hold negative literals")
        gpos, gneg, geq, grest = split_precondition(p.goal, f"{source}: :goal")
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
        a = atom(*TOKEN.findall(m.group(1)))
        order.setdefault(a, len(order))
    return order

