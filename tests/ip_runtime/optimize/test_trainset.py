"""`ip_runtime.optimize.trainset`: ip-optimize's training sets (`build_examples`): validator, planning, goal-check and
translation examples are labelled by the simulator, with both classes present and each planning example's action on a
shortest path."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.training import DOMAIN, PROBLEMS, _task

from ip_runtime.optimize import build_examples
from ip_runtime.planning.planner import optimal_plan
from signatures import DONE


def test_validator_examples_are_labelled_by_the_simulator():
    task = PROBLEMS[0].task(DOMAIN)
    for step, verdict in (("verify_state", "state_correct"), ("inverse_validate", "feasible"),
                          ("standard_validate", "feasible"), ("verdict", "feasible")):
        examples = build_examples(DOMAIN, PROBLEMS, step, 4, seed=0)
        assert len(examples) >= 8
        assert {bool(e[verdict]) for e in examples} == {True, False}  # both classes
        for e in examples:
            before = frozenset(e["current_state"])
            a = task.parse_action(e["action"])
            applicable = a.applicable(before)
            if step == "standard_validate":
                assert e["feasible"] == applicable
                continue
            if step == "verdict":
                assert e["feasible"] == (e["state_correct"] and applicable)
                continue
            correct = applicable and frozenset(e["claimed_state"]) == a.apply(before)
            assert e[verdict] == correct
            if step == "inverse_validate":
                inverted = DOMAIN.inverse(a).apply(a.apply(before))
                assert set(e["difference"]) == set(inverted ^ before)
                assert e["difference"] == [] or not applicable
    assert set(build_examples(DOMAIN, PROBLEMS, "verify", 4, seed=0)[0].inputs()) == {
        "domain", "current_state", "action", "claimed_state"}

def test_plan_goal_and_translate_examples_are_labelled_by_the_simulator():
    for e in build_examples(DOMAIN, PROBLEMS, "plan", 4, seed=0):
        t = _task(e["current_state"], e["goal"])
        d = len(optimal_plan(t)) if not t.is_goal(t.init) else 0
        if e["action"] == DONE:
            assert d == 0
            continue
        a = t.parse_action(e["action"])
        assert a.applicable(t.init) and frozenset(e["next_state"]) == a.apply(t.init)
        nxt = _task(a.apply(t.init), e["goal"])
        assert (0 if nxt.is_goal(nxt.init) else len(optimal_plan(nxt))) == d - 1
    goals = build_examples(DOMAIN, PROBLEMS, "check_goal", 4, seed=0)
    assert {e["goal_reached"] for e in goals} == {True, False}
    for e in goals:
        t = _task(e["final_state"], e["goal"])
        assert e["goal_reached"] == t.is_goal(t.init)
    for e, p in zip(build_examples(DOMAIN, PROBLEMS, "translate", 4, seed=0), PROBLEMS):
        assert e["task"] == p.text and set(e["init"]) == set(p.init) and set(e["goal"]) == set(p.goal_pos)
