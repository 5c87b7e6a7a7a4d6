"""PDDL domains and problems loaded through the `pddl` parser, grounded into set algebra.

A state is a frozenset of ground atoms written canonically as strings, ``"(on b1 b2)"``. A ground action
carries four atom sets: positive and negative preconditions, add and delete effects. The semantic rules:

- an action is applicable when every positive precondition is in the state and no negative one is;
- applying it removes the delete effects first, then adds the add effects (so an atom both deleted and
  added, as in ``(move robot1 room1 room1)``, stays true);
- a goal holds when every positive goal atom is in the state and no negative goal atom is.

Supported PDDL: STRIPS with typing, domain constants and negative preconditions/goals, i.e. conjunctions
of literals. Anything else is rejected with a message naming the construct.
"""

from __future__ import annotations

import functools
import hashlib
import os
import re
import sys
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Iterable, Iterator, Sequence

from pddl.logic.base import And, Not
from pddl.logic.predicates import Predicate
from pddl.logic.terms import Constant, Variable

from ip_runtime.errors import InputError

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
class Schema:
    """An action schema: parameters with types, literals over ``?var`` terms and constants."""

    name: str
    params: tuple[tuple[str, str], ...]  # (?var, type)
    pre_pos: tuple[Literal_, ...] = ()
    pre_neg: tuple[Literal_, ...] = ()
    add: tuple[Literal_, ...] = ()
    delete: tuple[Literal_, ...] = ()
    virtual: bool = False  # exists only in the validator's reasoning (e.g. cooking's inverse of add)

    @property
    def arity(self) -> int:
        return len(self.params)

    def signature(self) -> str:
        return "(" + " ".join([self.name, *(f"{v} - {t}" for v, t in self.params)]) + ")"

    def ground(self, args: Sequence[str]) -> "GroundAction":
        binding = {v: a for (v, _), a in zip(self.params, args)}

        def inst(lits: tuple[Literal_, ...]) -> frozenset[Atom]:
            return frozenset(atom(p, *(binding.get(t, t) for t in terms)) for p, terms in lits)

        return GroundAction(
            name=self.name,
            args=tuple(args),
            pre_pos=inst(self.pre_pos),
            pre_neg=inst(self.pre_neg),
            add=inst(self.add),
            delete=inst(self.delete),
        )


@dataclass(frozen=True)
class GroundAction:
    name: str
    args: tuple[str, ...]
    pre_pos: frozenset[Atom] = field(default_factory=frozenset)
    pre_neg: frozenset[Atom] = field(default_factory=frozenset)
    add: frozenset[Atom] = field(default_factory=frozenset)
    delete: frozenset[Atom] = field(default_factory=frozenset)

    def __str__(self) -> str:
        return atom(self.name, *self.args)

    def unsatisfied(self, state: State) -> list[str]:
        """Every precondition the state violates, as atoms; a violated negative one as ``(not (p x))``."""
        missing = sorted(self.pre_pos - state)
        present = sorted(f"(not {a})" for a in self.pre_neg & state)
        return missing + present

    def applicable(self, state: State) -> bool:
        return self.pre_pos <= state and not (self.pre_neg & state)

    def apply(self, state: State) -> State:
        """Delete effects first, then add effects; preconditions are not checked here."""
        return (state - self.delete) | self.add


# ---------------------------------------------------------------------------------------------- domain
def _terms(pred: Predicate) -> tuple[str, ...]:
    out = []
    for t in pred.terms:
        if isinstance(t, Variable):
            out.append("?" + str(t.name).lower())
        elif isinstance(t, Constant):
            out.append(str(t.name).lower())
        else:  # pragma: no cover - the parser only yields these two
            raise InputError(f"unsupported term {t!r}")
    return tuple(out)


def _literals(formula, where: str) -> tuple[list[Literal_], list[Literal_]]:
    """Split a conjunction of literals into positive and negative literals."""
    if formula is None:
        return [], []
    parts = formula.operands if isinstance(formula, And) else (formula,)
    pos: list[Literal_] = []
    neg: list[Literal_] = []
    for f in parts:
        if _is_cost(f):  # :action-costs: (increase (total-cost) n) and (= (total-cost) 0) do not change states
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
            raise InputError(
                f"{where}: only conjunctions of literals are supported, got {type(f).__name__}: {f}"
            )
    return pos, neg


# Requirements the reader and the simulator support; anything else is refused by name before parsing.
# :equality is accepted for IPC files that declare it without using it (an `=` literal is still refused
# as an unsupported construct); with :action-costs, the (total-cost) terms are read and ignored: a plan's
# validity does not depend on its cost. A negative precondition is accepted without :negative-preconditions, as
# Fast Downward and unified-planning accept it (checked here: see docs/domains.md).
SUPPORTED_REQUIREMENTS = (":strips", ":typing", ":negative-preconditions", ":equality", ":action-costs")
_COMMENT = re.compile(r";[^\n]*")


def _precheck(text: str, source: str) -> None:
    """Errors the parser reports badly, found first: unbalanced parentheses (at the line where the
    unclosed ``(`` is, judged by indentation) and unsupported requirements (by name)."""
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
    m = re.search(r"\(\s*:requirements\b([^()]*)\)", joined, flags=re.I)
    if m:
        for req in m.group(1).split():
            if req.lower() not in SUPPORTED_REQUIREMENTS:
                line = joined[: m.start()].count("\n") + 1
                raise InputError(
                    f"unsupported requirement {req} (supported: {', '.join(SUPPORTED_REQUIREMENTS)}; "
                    "STRIPS with typing, constants and negative preconditions)",
                    source=source, line=line,
                )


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
    p._parser = Lark(GRAMMAR_FILE.read_text(), parser="lalr", import_paths=[PARSERS_DIRECTORY],
                     start=p.start_symbol, transformer=p._transformer, cache=cache)
    return p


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

    @classmethod
    def load(cls, path: str | Path) -> "DomainModel":
        return cls.parse(read_text(path, "domain"), source=str(path))

    @classmethod
    def parse(cls, text: str, source: str = "<domain>") -> "DomainModel":
        _precheck(text, source)
        raw, text = text, text.lower()  # PDDL names are case-insensitive: LOAD-TRUCK is load-truck
        try:
            d = _parse_with(_domain_parser(), text)
        except Exception as exc:  # lark and pddl raise many kinds; all are syntax errors for us
            raise _parse_error(exc, source) from None
        # The parser hands back sets, whose order changes with PYTHONHASHSEED: everything is ordered here
        # (predicates as the file declares them, the rest by name), so prompts, schemas and cache keys
        # are the same in every process.
        order = _declaration_order(text, ":predicates")
        types = {k: v for k, v in sorted((str(k).lower(), (str(v).lower() if v else None)) for k, v in dict(d.types).items())}
        constants = dict(sorted(
            (str(c.name).lower(), (str(c.type_tag).lower() if c.type_tag else "object")) for c in d.constants
        ))
        preds = sorted(d.predicates, key=lambda p: (order.get(str(p.name).lower(), len(order)), str(p.name).lower()))
        predicates: dict[str, tuple[str, ...]] = {}
        for p in preds:
            predicates[str(p.name).lower()] = tuple(_type_of(t) for t in p.terms)
        schemas: dict[str, Schema] = {}
        for a in sorted(d.actions, key=lambda a: str(a.name)):
            where = f"{source}: action {a.name}"
            params = tuple(("?" + str(v.name).lower(), _type_of(v)) for v in a.parameters)
            pre_pos, pre_neg = _literals(a.precondition, where + " precondition")
            add, delete = _literals(a.effect, where + " effect")
            schemas[str(a.name).lower()] = Schema(
                name=str(a.name).lower(),
                params=params,
                pre_pos=tuple(pre_pos),
                pre_neg=tuple(pre_neg),
                add=tuple(add),
                delete=tuple(delete),
            )
        model = cls(str(d.name).lower(), types, constants, predicates, schemas, source, text, raw)
        for s in schemas.values():
            model.check_schema(s, f"{source}: action {s.name}")
        return model

    # ---- typing
    def is_subtype(self, t: str, required: str) -> bool:
        seen = set()
        cur: str | None = t
        while cur is not None and cur not in seen:
            if cur == required or required == "object":
                return True
            seen.add(cur)
            cur = self.types.get(cur)
        return False

    def check_schema(self, s: Schema, where: str) -> None:
        """Every literal names a declared predicate with the right arity and known terms."""
        variables = {v for v, _ in s.params}
        for group in (s.pre_pos, s.pre_neg, s.add, s.delete):
            for pred, terms in group:
                if pred not in self.predicates:
                    raise InputError(f"{where}: unknown predicate {pred!r}")
                if len(terms) != len(self.predicates[pred]):
                    raise InputError(
                        f"{where}: predicate {pred!r} takes {len(self.predicates[pred])} "
                        f"arguments, got {len(terms)}"
                    )
                for t in terms:
                    if t.startswith("?") and t not in variables:
                        raise InputError(f"{where}: unbound variable {t}")
                    if not t.startswith("?") and t not in self.constants:
                        raise InputError(f"{where}: unknown constant {t!r}")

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
    tags = sorted(str(t).lower() for t in (getattr(term, "type_tags", None) or ()))
    if len(tags) > 1:
        raise InputError(f"either-types are not supported: {term}")
    return tags[0] if tags else "object"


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

    @classmethod
    def load(cls, path: str | Path) -> "ProblemModel":
        return cls.parse(read_text(path, "problem"), source=str(path))

    @classmethod
    def parse(cls, text: str, source: str = "<problem>") -> "ProblemModel":
        _precheck(text, source)
        text = text.lower()
        try:
            p = _parse_with(_problem_parser(), text)
        except Exception as exc:
            raise _parse_error(exc, source) from None
        # objects in the order the file declares them (the parser's set order changes with PYTHONHASHSEED)
        order = _declaration_order_flat(text, ":objects")
        objects = {str(o.name).lower(): (str(o.type_tag).lower() if o.type_tag else "object")
                   for o in sorted(p.objects, key=lambda o: (order.get(str(o.name).lower(), len(order)), str(o.name)))}
        init_pos, init_neg = _literals(And(*p.init) if p.init else None, f"{source}: :init")
        if init_neg:
            raise InputError(f"{source}: :init may not hold negative literals")
        gpos, gneg = _literals(p.goal, f"{source}: :goal")
        # keep the goal in the order the file writes it: reports and feedback scan it in that order
        order = _goal_order(text)
        g_pos = [atom(n, *a) for n, a in gpos]
        g_neg = [atom(n, *a) for n, a in gneg]
        g_pos.sort(key=lambda a: order.get(a, len(order)))
        g_neg.sort(key=lambda a: order.get(a, len(order)))
        return cls(
            name=str(p.name).lower(),
            domain_name=str(p.domain_name).lower(),
            objects=objects,
            init=frozenset(atom(n, *a) for n, a in init_pos),
            goal_pos=tuple(g_pos),
            goal_neg=tuple(g_neg),
            source=source,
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
        for obj, typ in problem.objects.items():
            if typ != "object" and typ not in domain.types:
                raise InputError(f"object {obj!r} has undeclared type {typ!r}", source=problem.source)
        for a in sorted(problem.init):
            self.check_atom(a, where=f"{problem.source}: :init")
        for a in problem.goal_pos + problem.goal_neg:
            self.check_atom(a, where=f"{problem.source}: :goal")
        self.init: State = problem.init
        self.goal_pos = frozenset(problem.goal_pos)
        self.goal_neg = frozenset(problem.goal_neg)

    @classmethod
    def load(cls, domain_path: str | Path, problem_path: str | Path, virtual: Iterable[Schema] = ()) -> "Task":
        return cls(DomainModel.load(domain_path), ProblemModel.load(problem_path), virtual)

    # ---- checking names
    def objects_of(self, typ: str) -> list[str]:
        return sorted(o for o, t in self.objects.items() if self.domain.is_subtype(t, typ))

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
        return s.ground(args)

    def parse_action(self, text: str, where: str = "action") -> GroundAction:
        name, args = parse_atom(text)
        return self.ground(name, args, where)

    # ---- semantics
    def unsatisfied_goals(self, state: State) -> list[str]:
        """Goal atoms the state violates, in the problem's goal order; negative ones as ``(not ...)``."""
        missing = [a for a in self.problem.goal_pos if a not in state]
        extra = [f"(not {a})" for a in self.problem.goal_neg if a in state]
        return missing + extra

    def goal_list(self) -> list[str]:
        """The goal as prompts write it: positive atoms, then ``(not atom)`` for the negative ones."""
        return list(self.problem.goal_pos) + [f"(not {a})" for a in self.problem.goal_neg]

    def is_goal(self, state: State) -> bool:
        return self.goal_pos <= state and not (self.goal_neg & state)

    def grounding_size(self) -> int:
        """How many type-correct ground actions `ground_actions` would build (without building them)."""
        total = 0
        for s in self.domain.schemas.values():
            k = 1
            for _, t in s.params:
                k *= len(self.objects_of(t))
            total += k
        return total

    @functools.cached_property
    def ground_actions(self) -> tuple[GroundAction, ...]:
        """Every type-correct ground action of the domain (not the virtual ones), in a stable order."""
        out = []
        for s in self.domain.schemas.values():
            pools = [self.objects_of(t) for _, t in s.params]
            for args in product(*pools):
                out.append(s.ground(args))
        return tuple(out)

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
            if not (ga.pre_pos <= cur and not ga.pre_neg & cur):  # `applicable`, inlined: the batch path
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
