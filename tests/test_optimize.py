"""ip-optimize: simulator-labelled training sets, the metric, a BootstrapFewShot run whose saved program the
loop loads and sends, and one-line errors. Offline, with the scripted oracle (tests/support/scripted.py)."""

from __future__ import annotations

import json
import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import dspy
import pytest

from ip_runtime.cli.optimize import compose_config
from ip_runtime.cli.optimize import main as optimize_cli
from ip_runtime.domains import load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.generators import generate
from ip_runtime.lm import TranscriptWriter, read_transcript
from ip_runtime.optimize import StepMetric, build_examples, optimize
from ip_runtime.planning.planner import optimal_plan
from ip_runtime.run.job import settings_from as run_settings
from ip_runtime.sim.model import ProblemModel
from pipelines.config import MethodConfig, Schedule
from pipelines.program import MethodProgram, ProgramSettings
from pipelines.programs import load_program
from support.scripted import oracle_factory
from pipelines.steps import TypedStep

SETTINGS = ProgramSettings(max_refinements=10, translate=True, translation_attempts=3, execute=False, max_tokens=None)


def StateVerifier(*args, **kw):
    return TypedStep("verify_state", *args, **kw)


def NextActionPlanner(*args, **kw):
    return TypedStep("plan_next", *args, **kw)
from signatures import DONE, vocabulary

DOMAIN = load_domain("blocksworld")
PROBLEMS = generate(DOMAIN, 3, 3, 5)


def _task(state, goal):
    pos = [g for g in goal if not g.startswith("(not ")]
    neg = [g[5:-1] for g in goal if g.startswith("(not ")]
    return DOMAIN.task(ProblemModel.parse(DOMAIN.problem_pddl("t", 3, list(state), pos, neg)))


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


def test_bootstrap_program_is_saved_loaded_and_sent_by_the_loop(tmp_path):
    out = tmp_path / "verify.json"
    cfg = compose_config(["step=verify", "count=4", "per_problem=2", "max_bootstrapped_demos=2",
                          "max_labeled_demos=3", f"out={out}", "progress=false", "cache=false"])
    r = optimize(cfg, lm_factory=oracle_factory(DOMAIN, PROBLEMS))
    assert r.before == 100.0 and r.after == 100.0 and r.demos == 3 and r.dev_examples > 0
    meta = json.loads(out.with_suffix(".meta.json").read_text())
    assert meta["config"]["seed"] == 1 and meta["result"]["after"] == 100.0
    assert meta["load_with"] == f"+method.programs.verify_state={out}"
    saved_demos = json.loads(out.read_text())["predict"]["demos"]
    assert len(saved_demos) == 3 and load_program(StateVerifier(), out).predict.demos

    # the loop loads it into its verify_state module and sends its demos
    method = MethodConfig(name="ip_opt", validator="inverse", demos="none", programs={"verify_state": str(out)},
                          steps=["verify_state", "invert_action", "diff_states", "verdict", "check_goal"])
    loop = MethodProgram(DOMAIN, vocabulary(DOMAIN, 3), method, Schedule(), SETTINGS, {})
    writer = TranscriptWriter(tmp_path / "t.jsonl")
    lm = oracle_factory(DOMAIN, PROBLEMS[:1])(writer)
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()):
        loop(PROBLEMS[0].text, max_steps=12)
    writer.close()
    lines = list(read_transcript(tmp_path / "t.jsonl"))
    verify = [x for x in lines if x["tags"].get("step") == "verify_state"]
    others = [x for x in lines if x["tags"].get("step") == "invert_action"]
    assert verify and others
    assert len(verify[0]["messages"]) == 2 + 2 * len(saved_demos)  # system, demo pairs, the question
    assert saved_demos[0]["action"] in json.dumps(verify[0]["messages"][1:-1])
    assert len(others[0]["messages"]) == 2  # demos: none, and no program for this step


def test_programs_config_and_mismatched_files(tmp_path, composed):
    cfg = composed(["+method.programs.verify_state=outputs/x.json"])
    assert run_settings(cfg).method.programs == {"verify_state": "outputs/x.json"}
    with pytest.raises(ValueError, match="not steps of this method"):
        MethodConfig(name="m", validator="none", programs={"verfy_state": "x.json"})
    with pytest.raises(InputError, match="not found"):
        StateVerifier(program=str(tmp_path / "missing.json"))
    path = tmp_path / "v.json"
    StateVerifier([dspy.Example(current_state=["(a)"], action="(x)", claimed_state=[], resulting_state=[],
                                state_correct=True, domain="d")]).save(str(path))
    with pytest.raises(InputError, match="not a saved program of step plan_next"):
        NextActionPlanner(program=str(path))


@pytest.mark.parametrize("args, message", [
    (["step=fly"], "unknown or unsupported step 'fly'"),
    (["optimizer=sgd"], "optimizer"),
    (["optimizer=gepa"], "reflection_lm"),
    (["nosuchkey=1"], "nosuchkey"),
    (["count"], "expected key=value"),
])
def test_bad_input_exits_2_with_one_line(args, message, capsys):
    assert optimize_cli(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("ip-optimize: error:") and message in err and err.count("\n") == 1


def test_whole_program_optimisation_saves_a_program_that_ip_run_loads_and_sends(tmp_path, composed):
    from ip_runtime.optimize.config import draw_problems as _problems
    from ip_runtime.optimize.job import settings_from as optimize_settings
    from ip_runtime.run.job import run

    out = tmp_path / "ip.json"
    overrides = ["target=program", "method=inverse_prompt", "count=3", "max_bootstrapped_demos=1",
                 "max_labeled_demos=1", f"out={out}", "progress=false", "cache=false", "max_refinements=1"]
    cfg = compose_config(overrides)
    s = optimize_settings(cfg)
    problems, _ = _problems(DOMAIN, s)
    r = optimize(cfg, lm_factory=oracle_factory(DOMAIN, problems))
    assert r.step == "program" and r.before == 100.0 and r.after == 100.0 and r.demos > 0
    state = json.loads(out.read_text())
    verify = state["check_verify_state.predict"]["demos"]
    assert verify and all(d.get("augmented") for d in verify)  # bootstrapped from a solved episode
    meta = json.loads(out.with_suffix(".meta.json").read_text())
    assert meta["load_with"] == f"program={out}" and meta["target"] == "program"
    assert not set(meta["problems"]["train"]) & set(meta["problems"]["dev"])

    # ip-run program=<file> loads it, and the run sends its demos (and not without it)
    eval_problems = generate(DOMAIN, 3, 1, 0)
    sent = {}
    for label, extra in (("with", [f"program={out}"]), ("without", [])):
        run_cfg = composed(["count=1", "max_refinements=1", "cache=false", "progress=false",
                            f"run_dir={tmp_path / label}", *extra])
        run(run_cfg, lm_factory=oracle_factory(DOMAIN, eval_problems))
        lines = list(read_transcript(tmp_path / label / "transcripts.jsonl"))
        sent[label] = [x["messages"] for x in lines if x["tags"].get("step") == "verify_state"][0]
    assert sent["with"] != sent["without"]
    assert verify[0]["action"] in json.dumps(sent["with"])
