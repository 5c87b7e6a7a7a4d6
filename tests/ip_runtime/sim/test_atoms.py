"""`ip_runtime.sim.atoms`: atoms as canonical text (lower case, single spaces), read back from any spacing and case;
states formatted sorted and diffed both ways; a construct clipped to one bounded line. Text that is not one flat
parenthesised list of names is an InputError quoting it."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest

from ip_runtime.core.errors import InputError
from ip_runtime.sim.atoms import (
    TOKEN,
    atom,
    canonical,
    clip,
    diff_states,
    format_state,
    parse_atom,
)


def test_atom_writes_lower_case_with_single_spaces():
    assert atom("On", "B1", "b2") == "(on b1 b2)"
    assert atom("handempty") == "(handempty)"


def test_parse_atom_reads_any_spacing_and_case():
    assert parse_atom("(on b1 b2)") == ("on", ("b1", "b2"))
    assert parse_atom("  ( ON\tB1 \n  b2 )  ") == ("on", ("b1", "b2"))
    assert parse_atom("(handempty)") == ("handempty", ())
    assert parse_atom("(at-robby rooma)") == ("at-robby", ("rooma",))


def test_canonical_makes_two_spellings_of_one_atom_one_string():
    assert canonical("( On  B1   B2 )") == "(on b1 b2)" == canonical("(on b1 b2)")
    assert canonical("(HandEmpty)") == "(handempty)"


@pytest.mark.parametrize("text, message", [
    ("on b1 b2", "not an atom of the form (name arg ...): 'on b1 b2'"),
    ("(on b1 b2", "not an atom of the form (name arg ...): '(on b1 b2'"),
    ("(on (b1) b2)", "not an atom of the form (name arg ...): '(on (b1) b2)'"),
    ("(on b1) (on b2)", "not an atom of the form (name arg ...): '(on b1) (on b2)'"),
    ("", "not an atom of the form (name arg ...): ''"),
    ("  (  )  ", "empty atom: '( )'"),  # stripped; the message, as every InputError's, on single spaces
])
def test_parse_atom_refuses_what_is_not_one_flat_atom_quoting_it(text, message):
    with pytest.raises(InputError) as ei:
        parse_atom(text)
    assert str(ei.value) == message
    with pytest.raises(InputError):
        canonical(text)


def test_token_is_a_run_of_anything_but_blanks_and_parentheses():
    assert TOKEN.findall("(a-b ?x\tc_1)(d)") == ["a-b", "?x", "c_1", "d"]


def test_format_state_sorts_and_joins_by_spaces():
    assert format_state({"(on b a)", "(clear b)", "(on a table)"}) == "(clear b) (on a table) (on b a)"
    assert format_state([]) == ""


def test_diff_states_gives_the_atoms_only_in_each_sorted():
    a = ["(p z)", "(q)", "(p a)", "(q)"]
    b = frozenset({"(q)", "(r)"})
    assert diff_states(a, b) == (["(p a)", "(p z)"], ["(r)"])
    assert diff_states(b, b) == ([], [])


def test_clip_puts_text_on_one_line_cut_to_n_characters():
    assert clip("(and\n   (p)\t(q))") == "(and (p) (q))"
    assert clip("x" * 120) == "x" * 120
    assert clip("x" * 121) == "x" * 120 + "..."
    assert clip("abcdef", n=3) == "abc..."
