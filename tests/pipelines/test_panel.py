"""Critic panels: the verdicts of several critics are combined (any_reject, majority) and each is recorded, and the combined feedback is what the re-planner hears."""

from __future__ import annotations

import os
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.scripted import Oracle
from pipelines.config import MethodConfig
from support.branching_problem import play
from support.branching_problem import PROBLEM
from support.branching_problem import DOMAIN
from support.branching_problem import TASK


# ---------------------------------------------------------------------------------------------- critic panels
def test_a_critic_panel_combines_verdicts_and_records_each():
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    bad = next(a for a in TASK.ground_actions if not a.applicable(TASK.init))

    def answer(step, x):
        if step == "plan_next" and not x["previous_actions"] and "feedback" not in x:
            return {"action": str(bad), "next_state": sorted(TASK.init)}
        if step == "standard_validate":  # a lenient self-critic: accepts every step
            return {"resulting_state": x["current_state"], "feasible": True, "reason": "looks fine"}
        return oracle(step, x)

    panel = {"self_critique": ["standard_validate"], "second": [{"standard_validate": {"as": "again"}}]}
    veto = MethodConfig(name="p", demos="none", steps=["check_preconditions", "check_goal_rules"], critics=panel)
    res, eng, score, _ = play(veto, answer, refinements=1)
    first = res.steps[0]
    assert first.verdict is False and first.critics["combine"] == "any_reject"
    assert [(c["critic"], c["verdict"]) for c in first.critics["verdicts"]] == [
        ("steps", False), ("self_critique", True), ("second", True)]
    assert first.feedback.startswith("[steps] ")
    replan = [x for s, x, _ in eng.calls if s == "replan_next"]
    assert replan and replan[0]["feedback"] == first.feedback  # the combined feedback is what the re-planner hears
    assert score.success
    majority = MethodConfig(name="p", demos="none", steps=["check_preconditions", "check_goal_rules"],
                            critics=panel, combine="majority")
    res, _, _, _ = play(majority, answer)
    assert res.steps[0].verdict is True  # two soft critics outvote the hard one
