"""Atoms and states as canonical text: the vocabulary every other part of the PDDL layer speaks.

A state is a frozenset of ground atoms written canonically as strings, ``"(on b1 b2)"`` (closed world:
an atom not in the set is false). PDDL names are case-insensitive: the canonical form is lower case with
single spaces, so two spellings of one atom are one string.
"""

from __future__ import annotations

import re
from typing import Iterable

from ip_runtime.core.errors import InputError

__all__ = ["Atom", "State", "TOKEN", "atom", "parse_atom", "canonical", "format_state", "diff_states", "clip"]

Atom = str
State = frozenset[str]

TOKEN = re.compile(r"[^\s()]+")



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
    tokens = TOKEN.findall(s[1:-1].lower())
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


def clip(text: str, n: int = 120) -> str:
    """``text`` on one line, cut to ``n`` characters: a construct quoted in a one-line error."""
    text = " ".join(text.split())
    return text if len(text) <= n else text[:n] + "..."

