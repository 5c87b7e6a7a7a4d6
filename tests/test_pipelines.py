"""Control flow of the self-correction loop, offline, with scripted models (tests/support/scripted.py)."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import dspy
import pytest

from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.runtime import SymbolicRuntime
from ip_runtime.scoring import score_episode
from pipelines.config import MethodConfig, Ramp, Schedule
from pipelines.demos import load_demos
from pipelines.program import MethodProgram, ProgramSettings
from signatures import vocabulary
from support.scripted import Oracle, scripted_lm

DOMAIN = load_domain("blocksworld")
PROBLEM = generate(DOMAIN, 3, 1, 0)[0]
TASK = PROBLEM.task(DOMAIN)

METHODS = {
    "external_validator": dict(validator="external", steps=["check_preconditions", "check_goal_rules"]),
    "self_correction": dict(validator="standard", steps=["standard_validate", "check_goal"]),
    "inverse_prompt": dict(validator="inverse", steps=["verify_state", "invert_action", "diff_states", "verdict", "check_goal"]),
    "inverse_prompt_fused": dict(validator="inverse", steps=["inverse_validate", "check_goal"]),
    "inverse_prompt_computed": dict(validator="inverse", difference="computed", verdict="computed",
                                    steps=["verify_state", "invert_action", "diff_states", "check_goal"]),
}


def method(name: str, **kw) -> MethodConfig:
    base = METHODS.get(name, dict(validator="none", steps=[]))
    return MethodConfig(name=name, demos="none", **{**base, **kw})


def settings(**kw) -> ProgramSettings:
    return ProgramSettings(**{**dict(max_refinements=10, translate=True, translation_attempts=3, execute=False,
                                     max_tokens=None), **kw})


def run_loop(answer, m: MethodConfig, schedule: Schedule | None = None, execute: bool = False, runtime=None, **kw):
    """Play one episode with a scripted model, then score it as ip-run does."""
    vocab = vocabulary(DOMAIN, 3)
    max_steps = kw.pop("max_steps", 16)
    program = MethodProgram(DOMAIN, vocab, m, schedule or Schedule(), settings(execute=execute, **kw),
                            load_demos(DOMAIN, m.demos))
    lm, eng = scripted_lm(answer)
    if runtime is not None:
        runtime.reset(TASK)
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()):
        res = program(PROBLEM.text, max_steps=max_steps, problem_id=PROBLEM.problem_id, external_task=TASK,
                      runtime=runtime)
    score = score_episode(TASK, res.plan, res.steps, res.prefixes, res.translation)
    res.steps, res.translation_ok, res.success = score.steps, score.translation_ok, score.success
    return res, eng


def simulated_success(plan: list[str]) -> bool:
    state = TASK.init
    for a in plan:
        ga = TASK.parse_action(a)
        if not ga.applicable(state):
            return False
        state = ga.apply(state)
    return TASK.is_goal(state)


class FirstStepWrong:
    """The oracle, except that the planner's very first answer is an inapplicable action."""

    def __init__(self, accept_everything: bool = False) -> None:
        self.oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
        self.accept_everything = accept_everything
        self.wrong_given = False

    def wrong_action(self) -> str:
        for ga in TASK.ground_actions:
            if not ga.applicable(TASK.init) and ga.name in ("pickup", "unstack"):
                return str(ga)
        raise AssertionError

    def __call__(self, step, x):
        if step in ("plan_next",) and not self.wrong_given:
            self.wrong_given = True
            a = TASK.parse_action(self.wrong_action())
            return {"action": str(a), "next_state": sorted(a.apply(frozenset(x["current_state"])))}
        if self.accept_everything:
            if step == "standard_validate":
                return {"resulting_state": x["current_state"], "feasible": True, "reason": "ok"}
            if step == "verify_state":
                return {"resulting_state": x["claimed_state"], "state_correct": True}
            if step == "invert_action":
                return {"inverse_action": x["action"], "inverted_state": x["resulting_state"]}
            if step == "diff_states":
                return {"difference": []}
            if step == "verdict":
                return {"feasible": True, "reason": "ok"}
            if step == "inverse_validate":
                return {"resulting_state": x["claimed_state"], "state_correct": True, "inverse_action": x["action"],
                        "inverted_state": x["current_state"], "difference": [], "feasible": True, "reason": "ok"}
        return self.oracle(step, x)


@pytest.mark.parametrize("name", list(METHODS))
def test_wrong_step_detected_feedback_replan_success(name):
    answer = FirstStepWrong()
    res, eng = run_loop(answer, method(name))
    assert res.error is None
    assert res.attempts == 2 and res.validator_accepted is True
    assert simulated_success(res.plan)
    first = [s for s in res.steps if s.attempt == 1]
    assert first[-1].verdict is False and first[-1].applicable is False and first[-1].feedback
    replans = [x for step, x, _ in eng.calls if step == "replan_next"]
    assert replans and first[-1].action in replans[0]["feedback"]
    if name.startswith("inverse_prompt") and name != "inverse_prompt_computed":
        assert first[-1].inverse_action and first[-1].difference  # the reasoning is recorded as typed fields
    if name == "inverse_prompt":
        assert " & " in first[-1].feedback  # the difference is the feedback
    later = [s for s in res.steps if s.attempt == 2]
    assert all(s.verdict and s.applicable and s.claimed_state_correct for s in later)


@pytest.mark.parametrize("name", ["self_correction", "inverse_prompt", "inverse_prompt_fused"])
def test_missed_error_is_a_false_accept(name):
    res, _ = run_loop(FirstStepWrong(accept_everything=True), method(name))
    assert res.validator_accepted is True
    assert not simulated_success(res.plan)
    bad = [s for s in res.steps if s.applicable is False]
    assert bad and all(s.verdict is True for s in bad)  # accepted although the simulator says inapplicable


def test_no_validator_is_one_pass():
    res, eng = run_loop(FirstStepWrong(), method("no_validator"))
    assert res.attempts == 1 and res.validator_accepted is None
    assert not simulated_success(res.plan)
    assert all(s.verdict is None for s in res.steps)


def test_temperature_schedule_ramps_per_refinement_and_caps():
    class AlwaysWrongPlanner(FirstStepWrong):
        def __call__(self, step, x):
            if step in ("plan_next", "replan_next"):
                self.wrong_given = False
                return super().__call__("plan_next", x)
            return super().__call__(step, x)

    res, eng = run_loop(AlwaysWrongPlanner(), method("self_correction"), max_refinements=6)
    assert res.attempts == 7 and res.validator_accepted is False
    plan_t = [t for step, _, t in eng.calls if step in ("plan_next", "replan_next")]
    assert plan_t == [0.0, 0.1, 0.2, 0.3, 0.4, 0.4, 0.4]
    val_t = [t for step, _, t in eng.calls if step == "standard_validate"]
    assert val_t == plan_t
    assert [t for step, _, t in eng.calls if step == "translate"] == [0.0]

    gemini = Schedule(name="gemini", translation=Ramp(start=1.0, cap=1.0), planning=Ramp(start=1.0, step=0.1, cap=1.4),
                      validation=Ramp(start=2.0, cap=2.0))
    res, eng = run_loop(AlwaysWrongPlanner(), method("self_correction"), schedule=gemini, max_refinements=5)
    assert [t for step, _, t in eng.calls if step in ("plan_next", "replan_next")] == [1.0, 1.1, 1.2, 1.3, 1.4, 1.4]
    assert {t for step, _, t in eng.calls if step == "standard_validate"} == {2.0}
    assert [t for step, _, t in eng.calls if step == "translate"] == [1.0]


def test_unreadable_planner_answer_is_a_failed_step_then_replanned():
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    seen = {"n": 0}

    def answer(step, x):
        if step == "plan_next" and seen["n"] == 0:
            seen["n"] += 1
            return "this is not json at all"
        if step == "plan_next" and seen["n"] == 1:
            seen["n"] += 1
            return {"action": "(teleport b1)", "next_state": []}
        return oracle(step, x)

    res, eng = run_loop(answer, method("inverse_prompt"))
    assert res.error is None and res.attempts == 2 and simulated_success(res.plan)
    failed = res.steps[0]
    assert failed.parse_error and failed.verdict is None and failed.attempt == 1
    assert "could not be read" in [x for s, x, _ in eng.calls if s == "replan_next"][0]["feedback"]


def test_ungroundable_action_is_a_failed_step():
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    seen = {"n": 0}

    def answer(step, x):
        if step == "plan_next" and not seen["n"]:
            seen["n"] = 1
            return {"action": "(stack b1)", "next_state": ["(arm-empty)"]}  # matches the pattern; wrong arity
        return oracle(step, x)

    res, _ = run_loop(answer, method("external_validator"))
    assert res.steps[0].parse_error and "stack takes 2 arguments" in res.steps[0].parse_error
    assert res.attempts == 2 and simulated_success(res.plan)


def test_bad_translation_is_retried_then_the_episode_fails_cleanly():
    calls = {"n": 0}
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})

    def answer(step, x):
        if step == "translate":
            calls["n"] += 1
            if calls["n"] == 1:
                return {"init": ["(on b1 b9)"], "goal": ["(on b1 b2)"]}  # an unknown object: does not parse
            if calls["n"] == 2:
                return {"init": ["(on b1)"], "goal": ["(on b1 b2)"]}  # wrong arity: not valid PDDL
        return oracle(step, x)

    res, eng = run_loop(answer, method("inverse_prompt"))
    assert calls["n"] == 3 and res.error is None and res.translation_ok and simulated_success(res.plan)
    fb = [x["feedback"] for s, x, _ in eng.calls if s == "translate"]
    assert fb[0] == "" and "rejected" in fb[1] and fb[1] != fb[2] and "arguments" in fb[2]

    res, _ = run_loop(lambda s, x: {"init": [], "goal": []} if s == "translate" else oracle(s, x), method("inverse_prompt"))
    assert res.error and "translation failed after 3" in res.error and res.plan == [] and res.attempts == 0


def test_whole_plan_mode_and_prefix_replanning():
    res, _ = run_loop(Oracle(DOMAIN, {PROBLEM.text: TASK}), method("inverse_prompt", plan_mode="whole"))
    assert res.attempts == 1 and simulated_success(res.plan)

    class SecondStepWrong(FirstStepWrong):
        def __call__(self, step, x):
            if step == "plan_next" and x["previous_actions"] and not self.wrong_given:
                self.wrong_given = True
                return {"action": "(putdown b3)", "next_state": x["current_state"]}
            if step == "plan_next":
                return self.oracle(step, x)
            return super().__call__(step, x)

    res, eng = run_loop(SecondStepWrong(), method("inverse_prompt", replan_from="prefix"))
    assert res.attempts == 2 and simulated_success(res.plan)
    replan = [x for s, x, _ in eng.calls if s == "replan_next"][0]
    assert len(replan["previous_actions"]) == 1  # re-planned from the accepted prefix


def test_execution_discrepancy_replans_from_the_observed_state():
    runtime = SymbolicRuntime(fault_rate=1.0, fault_actions=("unstack", "pickup"), seed=0)

    class Healing(SymbolicRuntime):
        """Slips on the first grasp only."""

        def execute(self, action):
            if not getattr(self, "slipped", False) and action.name in ("unstack", "pickup"):
                self.slipped = True
                from ip_runtime.runtime import Observation

                return Observation(self.state, executed=True, fault="slipped")
            return super().execute(action)

    res, eng = run_loop(Oracle(DOMAIN, {PROBLEM.text: TASK}), method("external_validator"), execute=True,
                        runtime=Healing())
    assert res.execution_replans == 1 and res.attempts == 2 and simulated_success(res.plan)
    fb = [x["feedback"] for s, x, _ in eng.calls if s == "replan_next"][0]
    assert "slipped" in fb and "observed" in fb
    del runtime


def test_method_config_rejects_bad_step_lists():
    with pytest.raises(ValueError, match="unknown step 'verify'"):
        MethodConfig(name="x", steps=["verify"])
    with pytest.raises(ValueError, match="listed twice"):
        MethodConfig(name="x", steps=["verify_state", "verify_state", "verdict"])
    with pytest.raises(ValueError, match="must end in a step that writes 'feasible'"):
        MethodConfig(name="x", steps=["verify_state"])
    with pytest.raises(ValueError, match="planning step"):
        MethodConfig(name="x", steps=["plan_next", "verdict_computed"])
    with pytest.raises(ValueError, match="check_goal_rules"):
        MethodConfig(name="x", validator="external", steps=["check_preconditions", "check_goal"])
    with pytest.raises(ValueError):
        MethodConfig(name="x", steps=[], bogus=1)
