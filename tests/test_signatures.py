"""Signatures: typed, documented, constrained per task; demos are data the simulator agrees with."""

from __future__ import annotations

import json

import dspy
import pytest
import yaml

import signatures as S
from ip_runtime.domains import available_domains, load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.sim.model import diff_states
from pipelines.demos import load_demos


def test_every_signature_has_instructions_and_described_fields():
    for name, sig in S.SIGNATURES.items():
        assert len(sig.instructions) > 40, name
        for field_name, f in sig.fields.items():
            desc = (f.json_schema_extra or {}).get("desc", "")
            assert desc and not desc.startswith("${"), (name, field_name)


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


def test_cooking_inverse_vocabulary_has_the_virtual_actions():
    v = S.vocabulary(load_domain("cooking"), 3)
    assert "(remove ingredient1 pot1)" in v.inverse_actions
    assert "(remove ingredient1 pot1)" not in v.actions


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


def test_whole_plan_steps_are_typed_models():
    v = S.vocabulary(load_domain("blocksworld"), 3)
    sig = S.constrained(S.PlanWhole, v)
    out = dspy.JSONAdapter().parse(sig, json.dumps({"plan": [{"action": "(pickup b1)", "state": ["(holding b1)"]}]}))
    assert isinstance(out["plan"][0], S.PlannedStep) and out["plan"][0].action == "(pickup b1)"


@pytest.mark.parametrize("dom", available_domains())
def test_demos_load_and_agree_with_the_simulator(dom):
    domain = load_domain(dom)
    demos = load_demos(domain, "default", max_demos=5)
    assert set(S.SIGNATURES) - set(demos) <= {"replan_whole"}, "every step has a demo (replan_whole falls back to plan_whole)"
    raw = yaml.safe_load(domain.demos_path().read_text())
    task = generate(domain, 2, 1, seed=0)[0].task(domain)  # the demos' objects, any domain's predicates
    for step, examples in raw.items():
        for e in examples:
            if step in ("plan_next", "replan_next"):
                a = task.parse_action(e["action"])
                s = frozenset(e["current_state"])
                assert a.applicable(s) and sorted(a.apply(s)) == sorted(e["next_state"])
            if step == "invert_action":
                inv = domain.inverse(task.parse_action(e["action"]))
                assert str(inv) == e["inverse_action"]
                assert sorted(inv.apply(frozenset(e["resulting_state"]))) == sorted(e["inverted_state"])
            if step == "diff_states":
                x, y = diff_states(e["current_state"], e["inverted_state"])
                assert sorted(x + y) == sorted(e["difference"])
            if step == "plan_whole":
                s = frozenset(e["current_state"])
                for st in e["plan"]:
                    a = task.parse_action(st["action"])
                    assert a.applicable(s)
                    s = a.apply(s)
                    assert sorted(s) == sorted(st["state"])


def test_demos_none_and_a_bad_file(tmp_path):
    domain = load_domain("blocksworld")
    assert load_demos(domain, "none") == {}
    bad = tmp_path / "d.yaml"
    bad.write_text("plan_next:\n  - {goal: [], action: '(pickup b1)'}\n")
    from ip_runtime.core.errors import InputError

    with pytest.raises(InputError, match="missing output fields"):
        load_demos(domain, str(bad))
