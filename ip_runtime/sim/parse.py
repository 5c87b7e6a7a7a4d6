"""The third-party PDDL parser (`pddl` 0.5.1) and everything this project does around it: the only
module that imports `pddl`.

Before parsing, `read_domain`/`read_problem` find what the parser reports badly (unbalanced parentheses,
at the line where they are; unsupported requirements and constructs, by name) and rewrite the quirks of
published files that Fast Downward, VAL and unified-planning accept (requirements used but not declared,
``object`` among the declared types, a type declared twice, an empty ``(:predicates)``, sections out of
order, an action without precondition or effect, constants used but not declared), with one warning line
per file naming them. Around the parser: its LALR tables from lark's cache, a clean transformer for every
file, and the 0.5.1 bugs worked around (the root type ``object``, a quantified goal, an action without
precondition or effect). What comes back is the parser's own objects; `ip_runtime.sim.lifting` reads them.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import re
import sys
from pathlib import Path
from typing import Any, Iterable

from ip_runtime.core.errors import InputError

__all__ = ["SUPPORTED_REQUIREMENTS", "IMPLIED", "implied", "read_domain", "read_problem", "log"]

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
# What a requirement includes by the PDDL definition (PDDL 1.2 and 2.1 for :adl and
# :quantified-preconditions, PDDL 3.1 for :fluents): a file declaring the one may use the others. `pddl`
# 0.5.1 applies this to some of its checks only (a type hierarchy under :adl alone is refused with "typing
# requirement is not specified"), so the included requirements are spelled out for it (`implied`).
IMPLIED = {
    ":adl": (":strips", ":typing", ":disjunctive-preconditions", ":equality", ":quantified-preconditions",
             ":conditional-effects"),
    ":quantified-preconditions": (":existential-preconditions", ":universal-preconditions"),
    ":fluents": (":numeric-fluents", ":object-fluents"),
}


def implied(requirements: Iterable[str]) -> set[str]:
    """``requirements`` with every requirement they include by the PDDL definition (`IMPLIED`),
    transitively: ``{":adl"}`` gives :adl, :strips, :typing, :disjunctive-preconditions, :equality,
    :quantified-preconditions, :existential-preconditions, :universal-preconditions, :conditional-effects."""
    out = set(requirements)
    todo = list(out)
    while todo:
        for r in IMPLIED.get(todo.pop(), ()):
            if r not in out:
                out.add(r)
                todo.append(r)
    return out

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
# the logger keeps the name it had before the PDDL model was split: scripts and tests filter on it
log = logging.getLogger("ip_runtime.sim.model")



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
    - (no warning) the requirements a declared one includes by the PDDL definition (`IMPLIED`: ``:adl``
      includes ``:typing``, ``:equality`` ...), added to ``:requirements`` for the parser;
    - ``object`` listed among the declared types (``(:types room object robot)``): dropped, it is the root;
    - an empty ``(:predicates)``: dropped.

    A file without any of these is returned unchanged (the common, fast case: a few regex scans)."""
    quirks: list[str] = []
    body = _COMMENT.sub("", text) if ";" in text else text
    if kind == "domain":
        m = _REQUIREMENTS.search(body)
        declared: set[str] = set(m.group(1).split()) if m else set()
        have = implied(declared)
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
        # what the declared requirements include, spelled out for the parser (no warning: the file is right)
        spelled = sorted(have - declared - set(needed) - set(silent))
        if needed or silent or spelled:
            add = " ".join(needed + silent + spelled)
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

def read_domain(text: str, source: str) -> tuple[Any, list[str]]:
    """The parser's domain for ``text`` (as read from the file) and the constants its actions name without
    declaring them (the problems declare them); InputError (one line) for what cannot be read."""
    _precheck(text, source)
    text = text.lower()  # PDDL names are case-insensitive: LOAD-TRUCK is load-truck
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
    return d, implicit


def read_problem(text: str, source: str) -> Any:
    """The parser's problem for ``text`` (as read from the file); InputError (one line) for what cannot be
    read."""
    _precheck(text, source)
    text = text.lower()
    try:
        return _parse_with(_problem_parser(), _normalize(text, source, "problem"))
    except Exception as exc:
        raise _parse_error(exc, source) from None

