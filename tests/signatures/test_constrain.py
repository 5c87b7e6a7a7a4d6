"""`signatures.constrain`: output fields typed to the domain's vocabulary accept exactly its actions (and done), its
atoms and negated goal atoms, with a state bounded in size; the constrained signature is derived once without touching
the base one, and an answer outside the vocabulary does not parse."""

from __future__ import annotations

import json

import dspy
import pytest

import signatures as S
from ip_runtime.domains import load_domain


@pytest.mark.parametrize("dom", ["blocksworld", "ballmoving", "cooking"])
def test_constrained_fields_accept_exactly_the_vocabulary(dom):
    import pydantic

    v = S.vocabulary(load_domain(dom), 3)
    plan = S.constrained(S.PlanNext, v)
    act = pydantic.TypeAdapter(plan.output_fields["action"].annotation)
    for a in v.actions + (S.DONE,):
        act.validate_python(a)
    for bad in ("(fly b1)", "pickup b1", "(pickup zz9)", "(pickup b1"):
        with pytest.raises(pydantic.ValidationError):
            act.validate_python(bad)
    state = pydantic.TypeAdapter(plan.output_fields["next_state"].annotation)
    k = v.max_state_atoms
    for i in range(0, len(v.atoms), k):
        assert state.validate_python(list(v.atoms[i:i + k])) == list(v.atoms[i:i + k])
    with pytest.raises(pydantic.ValidationError):
        state.validate_python([v.atoms[0]] * (k + 1))
    goal = pydantic.TypeAdapter(S.constrained(S.Translate, v).output_fields["goal"].annotation)
    goal.validate_python(["(not " + v.atoms[0] + ")", v.atoms[1]])
    inv = pydantic.TypeAdapter(S.constrained(S.InvertAction, v).output_fields["inverse_action"].annotation)
    for a in v.inverse_actions:
        inv.validate_python(a)
    assert S.constrained(S.PlanNext, v) is plan  # derived once, cached; the base is untouched
    assert S.PlanNext.output_fields["action"].annotation is str

def test_an_answer_outside_the_vocabulary_does_not_parse():
    v = S.vocabulary(load_domain("blocksworld"), 3)
    sig = S.constrained(S.PlanNext, v)
    adapter = dspy.JSONAdapter()
    ok = adapter.parse(sig, json.dumps({"action": "(pickup b1)", "next_state": ["(holding b1)"]}))
    assert ok["action"] == "(pickup b1)"
    with pytest.raises(dspy.utils.exceptions.AdapterParseError):
        adapter.parse(sig, json.dumps({"action": "(grab b1)", "next_state": []}))
    with pytest.raises(dspy.utils.exceptions.AdapterParseError):
        adapter.parse(sig, json.dumps({"action": "(pickup b1)", "next_state": ["(over b1 b2)"]}))
