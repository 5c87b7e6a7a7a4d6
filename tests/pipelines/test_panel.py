"""`pipelines.panel`: a critic panel's verdicts combined (`combine`).

What is checked: ``any_reject`` (one rejecting critic rejects the step) and ``majority`` (accepted when more critics
accept than reject, a tie rejects); a critic without a verdict counting on neither side; the feedback, every rejecting
critic's under its name in the panel's order (with a default line for a critic that gave none, and the count of
rejections under ``majority``); the edge cases: no critic at all, ties, no verdict on either side. ``combine()`` itself
reads any other ``how`` as ``majority``; an unknown value is stopped where a method is loaded (`MethodConfig.combine`),
which the last test checks. Through a whole scripted episode, each critic's verdict is recorded and the combined
feedback is what the re-planner hears.
"""

from __future__ import annotations

import os
from typing import Any

import pytest
from pydantic import ValidationError

from pipelines.config import MethodConfig
from pipelines.panel import combine

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.branching_problem import DOMAIN, PROBLEM, TASK, play
from support.scripted import Oracle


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


def critic(name: str, verdict: bool | None, feedback: str | None = "", **extra: Any) -> dict[str, Any]:
    return {"critic": name, "verdict": verdict, "feedback": feedback, **extra}


# ------------------------------------------------------------------------------------------- any_reject
def test_any_reject_accepts_when_no_critic_rejects() -> None:
    assert combine([critic("steps", True), critic("rules", True)], "any_reject") == (True, "")


def test_any_reject_rejects_when_one_critic_rejects_and_gives_its_feedback() -> None:
    verdicts = [critic("steps", True), critic("rules", False, "Step 2 (stack a b): (holding a) does not hold.")]
    assert combine(verdicts, "any_reject") == (False, "[rules] Step 2 (stack a b): (holding a) does not hold.")


def test_any_reject_gives_every_rejecting_critics_feedback_in_panel_order() -> None:
    verdicts = [critic("self", False, "The state is wrong."), critic("steps", True),
                critic("rules", False, "A precondition fails.")]
    assert combine(verdicts, "any_reject") == (False, "[self] The state is wrong. [rules] A precondition fails.")


def test_a_rejecting_critic_without_feedback_gets_a_default_line() -> None:
    for feedback in ("", None):
        assert combine([critic("quiet", False, feedback)], "any_reject") == (False, "[quiet] rejects the step.")


def test_any_reject_ignores_critics_without_a_verdict() -> None:
    assert combine([critic("skip", None), critic("steps", True)], "any_reject") == (True, "")
    assert combine([critic("skip", None), critic("also", None)], "any_reject") == (True, "")
    with_reject = [critic("skip", None, "unused"), critic("rules", False, "no")]
    assert combine(with_reject, "any_reject") == (False, "[rules] no")


def test_any_reject_of_an_empty_panel_accepts() -> None:
    assert combine([], "any_reject") == (True, "")


# --------------------------------------------------------------------------------------------- majority
def test_majority_accepts_when_more_critics_accept_than_reject() -> None:
    verdicts = [critic("a", True), critic("b", False, "b says no"), critic("c", True)]
    assert combine(verdicts, "majority") == (True, "")


def test_majority_rejects_when_more_reject_and_counts_the_rejections() -> None:
    verdicts = [critic("a", True), critic("b", False, "b says no"), critic("c", False, "c says no")]
    assert combine(verdicts, "majority") == (False, "2 of 3 critics reject the step. [b] b says no [c] c says no")


def test_majority_rejects_a_tie() -> None:
    verdicts = [critic("a", True), critic("b", False, "b says no")]
    assert combine(verdicts, "majority") == (False, "1 of 2 critics reject the step. [b] b says no")


def test_majority_counts_critics_without_a_verdict_on_neither_side() -> None:
    verdicts = [critic("a", True), critic("skip", None), critic("skip2", None)]
    assert combine(verdicts, "majority") == (True, "")
    one_each = [critic("a", True), critic("skip", None), critic("b", False, "no")]
    assert combine(one_each, "majority") == (False, "1 of 3 critics reject the step. [b] no")


def test_majority_with_no_verdict_on_either_side_rejects_saying_no_critic_accepted() -> None:
    verdicts = [critic("skip", None), critic("skip2", None)]
    assert combine(verdicts, "majority") == (False, "0 of 2 critics reject the step. No critic accepted the step.")


def test_majority_of_an_empty_panel_rejects() -> None:
    assert combine([], "majority") == (False, "0 of 0 critics reject the step. No critic accepted the step.")


@pytest.mark.parametrize("how", ["any_reject", "majority"])
def test_combine_reads_only_critic_verdict_and_feedback(how: str) -> None:
    verdicts = [critic("a", False, "no", reason="r", votes={"n": 3}, parse_error="x")]
    plain = [critic("a", False, "no")]
    assert combine(verdicts, how) == combine(plain, how)
    assert combine(verdicts, how)[0] is False


def test_a_method_refuses_an_unknown_way_to_combine_its_critics() -> None:
    assert MethodConfig(name="panel", combine="majority").combine == "majority"
    with pytest.raises(ValidationError, match="combine"):
        MethodConfig(name="panel", combine="unanimous")
