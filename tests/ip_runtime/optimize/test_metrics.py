"""`ip_runtime.optimize.metrics`: the simulator's metric of a step's answer (`StepMetric`): right answers score 1 and
wrong, unreadable, inapplicable or off-the-shortest-path ones 0, a translation is compared regardless of order, case and
spacing, and the feedback has GEPA's five-argument form."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import dspy
from support.training import DOMAIN, PROBLEMS, _task

from ip_runtime.optimize import StepMetric, build_examples
from ip_runtime.planning.planner import optimal_plan
from signatures import DONE


def test_metric_scores_right_and_wrong_answers():
    verify = StepMetric(DOMAIN, 3, "verify_state")
    e = build_examples(DOMAIN, PROBLEMS, "verify", 4, seed=0)[0]
    right = dspy.Prediction(resulting_state=e["resulting_state"], state_correct=e["state_correct"])
    wrong = dspy.Prediction(resulting_state=e["resulting_state"], state_correct=not e["state_correct"])
    assert verify(e, right) == 1.0 and verify(e, wrong) == 0.0
    assert verify(e, dspy.Prediction(failure="unreadable", state_correct=None)) == 0.0
    fb = verify.feedback(e, wrong, None, None, None)  # GEPA's five-argument form
    assert fb.score == 0.0 and "should be" in fb.feedback

    plan = StepMetric(DOMAIN, 3, "plan_next")
    e = next(x for x in build_examples(DOMAIN, PROBLEMS, "plan", 4, seed=0) if x["action"] != DONE)
    t = _task(e["current_state"], e["goal"])
    assert plan(e, dspy.Prediction(action=e["action"], next_state=e["next_state"])) == 1.0
    assert plan(e, dspy.Prediction(action=e["action"], next_state=e["current_state"])) == 0.0  # wrong state
    assert plan(e, dspy.Prediction(action=DONE, next_state=e["current_state"])) == 0.0
    bad = next(a for a in t.ground_actions if not a.applicable(t.init))
    assert plan(e, dspy.Prediction(action=str(bad), next_state=sorted(bad.apply(t.init)))) == 0.0
    d = len(optimal_plan(t))
    detour = [a for a in t.ground_actions if a.applicable(t.init)
              and len(optimal_plan(_task(a.apply(t.init), e["goal"]))) >= d]
    for a in detour:  # applicable, but off every shortest path
        assert plan(e, dspy.Prediction(action=str(a), next_state=sorted(a.apply(t.init)))) == 0.0

    tr = StepMetric(DOMAIN, 3, "translate")
    e = build_examples(DOMAIN, PROBLEMS, "translate", 1, seed=0)[0]
    shuffled = dspy.Prediction(init=[a.upper().replace(" ", "  ") for a in reversed(e["init"])], goal=e["goal"][::-1])
    assert tr(e, shuffled) == 1.0
    assert tr(e, dspy.Prediction(init=e["init"][1:], goal=e["goal"])) == 0.0
