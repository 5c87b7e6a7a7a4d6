"""`pipelines.proposals`: several proposals per step, in scripted episodes. k samples solve where one fails, with the
exact calls, seeds and temperatures and a step record per judged candidate; identical candidates are judged once,
``select: vote`` keeps the most proposed, and self-consistency submits the most frequent whole plan."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.branching_problem import DOMAIN, IP, PLAN, PROBLEM, TASK, play, wrong_state
from support.scripted import Oracle

from ip_runtime.cli.run import CONF_DIR
from pipelines.config import MethodConfig, load_method


class FirstWrongAt:
    """The oracle, except that the first proposal asked for at step `index` claims a wrong state."""

    def __init__(self, index: int) -> None:
        self.oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
        self.index = index
        self.asked = 0

    def __call__(self, step: str, x: dict):
        out = self.oracle(step, x)
        if step in ("plan_next", "replan_next") and len(x["previous_actions"]) == self.index:
            self.asked += 1
            if self.asked == 1:
                return {**out, "next_state": wrong_state(x)}
        return out

# ------------------------------------------------------------------------------------------- proposals: k
def test_two_proposals_solve_where_one_fails_with_the_exact_calls():
    one, eng1, s1, _ = play(MethodConfig(name="k1", demos="none", steps=IP), FirstWrongAt(1))
    two, eng2, s2, seeds = play(MethodConfig(name="k2", demos="none", steps=IP, proposals=2), FirstWrongAt(1))
    assert not s1.success and one.validator_accepted is False
    assert s2.success and two.validator_accepted is True and two.attempts == 1
    n = len(PLAN)
    # translate; step 1: plan + 4 checks; step 2: plan + 4 checks, rejected
    assert len(eng1.calls) == 1 + 5 + 5
    # translate; every step: plan + 4 checks; step 2 twice (its first candidate rejected); the goal check
    assert len(eng2.calls) == 1 + 5 * n + 5 + 1
    step2 = [s for s in two.steps if s.index == 1]  # every judged candidate has its step record
    assert [(s.verdict, s.candidate["candidate"], s.candidate["chosen"]) for s in step2] == [
        (False, 1, False), (True, 2, True)]
    assert [s.candidate["calls"] for s in step2] == [5, 5] and [s.candidate["judge_calls"] for s in step2] == [4, 4]
    assert all(s.candidate["prompt_tokens"] > 0 and s.candidate["completion_tokens"] > 0 for s in step2)
    # first_accepted: step 1's first candidate was accepted, no second one sampled
    assert len([s for s in two.steps if s.index == 0]) == 1
    # sample 2 is another request: another seed (the LM's plus 1), at the proposal temperature
    plans = [(seed, t) for step, seed, t in seeds if step == "plan_next"]
    assert plans[1:3] == [(0, 0.7), (1, 0.7)]

def test_identical_candidates_are_judged_once_and_vote_picks_the_most_proposed():
    method = MethodConfig(name="kv", demos="none", steps=IP, proposals=3, select="vote")
    res, eng, score, _ = play(method, Oracle(DOMAIN, {PROBLEM.text: TASK}))
    assert score.success
    n = len(PLAN)
    # every step: 3 identical proposals, judged once (4 checks)
    assert len(eng.calls) == 1 + n * (3 + 4) + 1
    assert len(res.steps) == n  # one distinct candidate a step, one record
    assert res.steps[0].candidate["samples"] == [1, 2, 3] and res.steps[0].candidate["count"] == 3
    assert res.steps[0].candidate["calls"] == 3 + 4
    # first_accepted: two identical wrong samples at step 2, the second is not judged again
    always_wrong = FirstWrongAt(1)
    always_wrong.asked = -10**6  # every proposal at step 2 is the wrong one
    lazy = MethodConfig(name="kf", demos="none", steps=IP, proposals=2)
    res, eng, score, _ = play(lazy, lambda step, x: (
        {**always_wrong.oracle(step, x), "next_state": wrong_state(x)}
        if step == "plan_next" and len(x["previous_actions"]) == 1 else always_wrong.oracle(step, x)))
    assert not score.success and len(eng.calls) == 1 + 5 + (5 + 1)
    (rejected,) = [s for s in res.steps if s.index == 1]
    assert rejected.candidate["samples"] == [1, 2] and rejected.candidate["calls"] == 6

def test_self_consistency_submits_the_most_frequent_whole_plan():
    plans = iter([0, 1, 0, 1, 1])  # two samples are a wrong plan (the same one), three the oracle's

    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})

    def answer(step, x):
        out = oracle(step, x)
        if step == "plan_whole" and next(plans) == 0:
            return {"plan": out["plan"][:1]}
        return out

    res, eng, score, _ = play(load_method(CONF_DIR / "method" / "self_consistency.yaml"), answer)
    (entry,) = res.plan_candidates
    assert [c["count"] for c in entry["candidates"]] == [2, 3, 2, 3, 3] and entry["chosen"] == 2
    assert score.success and [s for s, _, _ in eng.calls].count("plan_whole") == 5 and len(eng.calls) == 6
