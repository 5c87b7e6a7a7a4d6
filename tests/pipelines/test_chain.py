"""Votes on a step of the validator chain: a scripted vote pattern gives the exact majority (a tie rejects), and the votes are recorded in the step record and on the goal check."""

from __future__ import annotations

import os
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import dspy
import pytest
from support.scripted import Oracle, scripted_lm
from pipelines.config import MethodConfig, Schedule
from pipelines.program import MethodProgram
from support.branching_problem import VOCAB
from support.branching_problem import PLAN
from support.branching_problem import TASK
from support.branching_problem import DOMAIN
from support.branching_problem import play
from support.branching_problem import PROBLEM
from support.branching_problem import settings


# ------------------------------------------------------------------------------------------------ votes: n
@pytest.mark.parametrize("pattern, accepted", [
    ([True, False, True, False, True], True),
    ([False, True, False, True, True], True),
    ([True, False, False, True, False], False),
    ([True, False, True, False], False),  # a tie rejects
])
def test_a_scripted_vote_pattern_gives_the_exact_majority(pattern, accepted):
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    votes = iter(pattern)

    def answer(step, x):
        out = oracle(step, x)
        if step == "verdict":
            return {"feasible": next(votes), "reason": "scripted"}
        return out

    method = MethodConfig(name="v", demos="none", steps=["verify_state", "invert_action", "diff_states",
                                                          {"verdict": {"votes": len(pattern)}}, "check_goal"])
    program = MethodProgram(DOMAIN, VOCAB, method, Schedule(), settings(), {})
    lm, eng = scripted_lm(answer)
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()):
        base = program.base_context(list(TASK.goal_list()), TASK)
        a = PLAN[0]
        verdict, fb, fields, _ = program.check_step(base, VOCAB, 0, TASK.init, a, a.apply(TASK.init), [], 0)
    assert verdict is accepted
    rec = fields["votes"]["verdict"]
    assert [v["answer"]["feasible"] for v in rec["votes"]] == pattern
    assert rec["tie"] is (pattern.count(True) == pattern.count(False)) and rec["result"] is accepted
    assert rec["temperature"] == 0.7 and [s for s, _, _ in eng.calls].count("verdict") == len(pattern)
    assert {t for s, _, t in eng.calls if s == "verdict"} == {0.7}

def test_votes_are_in_the_step_record_and_on_the_goal_check():
    method = MethodConfig(name="v", demos="none", steps=[{"verify_state": {"votes": 3}}, "invert_action",
                                                          "diff_states", "verdict", {"check_goal": {"votes": 3}}])
    res, eng, score, seeds = play(method, Oracle(DOMAIN, {PROBLEM.text: TASK}))
    assert score.success
    assert all(len(s.votes["verify_state"]["votes"]) == 3 for s in score.steps)
    assert res.goal_checks and len(res.goal_checks[-1]["votes"]["check_goal"]["votes"]) == 3
    assert [seed for step, seed, _ in seeds if step == "verify_state"][:3] == [0, 1, 2]
