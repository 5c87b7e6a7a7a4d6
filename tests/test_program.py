"""The method as one DSPy program: every model step is a predictor of one module tree, save/load round-trips
it, method files are checked for their data flow when they load, a new step needs a signature and a
registration only, and the program never sees the true task. Offline, with the scripted oracle."""

from __future__ import annotations

import inspect
import json
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import dspy
import pytest

from ip_runtime.domains import REPO_ROOT, load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.generators import generate
from ip_runtime.lm import TranscriptWriter, read_transcript
from ip_runtime.run.job import settings_from
from ip_runtime.scoring import score_episode
from pipelines.config import MethodConfig, Schedule, load_method
from pipelines.contract import STEPS, register_step
from pipelines.demos import load_demos
from pipelines.program import MethodProgram, ProgramSettings
from pipelines.programs import load_whole_program
from signatures import vocabulary
from support.configs import METHODS, composed
from support.scripted import Oracle, scripted_lm

DOMAIN = load_domain("blocksworld")
PROBLEM = generate(DOMAIN, 3, 1, 0)[0]
TASK = PROBLEM.task(DOMAIN)
VOCAB = vocabulary(DOMAIN, 3)
SETTINGS = ProgramSettings(max_refinements=3, translate=True, translation_attempts=3, execute=False, max_tokens=None)
BIN = Path(sys.executable).parent


def composed_method(name: str) -> MethodConfig:
    return settings_from(composed([f"method={name}"])).method


def play(program: MethodProgram, answer=None, transcript: Path | None = None):
    writer = TranscriptWriter(transcript) if transcript else None
    lm, eng = scripted_lm(answer or Oracle(DOMAIN, {PROBLEM.text: TASK}), transcript=writer)
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()):
        res = program(PROBLEM.text, max_steps=12, problem_id=PROBLEM.problem_id, external_task=TASK)
    if writer:
        writer.close()
    return res, eng


@pytest.mark.parametrize("name", METHODS)
def test_every_model_step_of_a_shipped_method_is_a_predictor(name):
    method = composed_method(name)
    program = MethodProgram(DOMAIN, VOCAB, method, Schedule(), SETTINGS, load_demos(DOMAIN, method.demos))
    names = {n for n, _ in program.named_predictors()}
    # the steps, the no-inverse fallback's and the critic panel's (pipelines.config.MethodConfig.model_entries)
    model_steps = [e.alias for e in method.model_entries if e.spec.kind == "model"]
    planning = set() if method.plan_mode == "classical" else {"planner.predict", "replanner.predict"}  # LLM+P
    assert names == {"translator.predict", *planning, *(f"check_{a}.predict" for a in model_steps)}
    # the method's steps as listed in its file, every model one among the predictors
    for e in method.entries:
        assert (f"check_{e.alias}.predict" in names) == (e.spec.kind == "model")
    # the program plays an episode end to end with the scripted oracle and solves it
    res, _ = play(program)
    assert score_episode(TASK, res.plan, res.steps, res.prefixes, res.translation).success


def test_save_then_load_gives_identical_prompts(tmp_path):
    method = composed_method("inverse_prompt")
    program = MethodProgram(DOMAIN, VOCAB, method, Schedule(), SETTINGS, load_demos(DOMAIN, method.demos))
    # change every predictor a little: an instruction, and a demo of its own
    program.check_verify_state.predict.signature = program.check_verify_state.predict.signature.with_instructions(
        "Apply the action. Say whether the claimed state is right.")
    demo = dict(load_demos(DOMAIN, "default")["verify_state"][0])
    demo["action"] = "(pickup b3)"
    program.check_verify_state.predict.demos = [dspy.Example(**demo).with_inputs("domain", "current_state", "action",
                                                                                  "claimed_state")]
    path = tmp_path / "program.json"
    program.save(str(path))
    state = json.loads(path.read_text())
    assert set(state) - {"metadata"} == {n for n, _ in program.named_predictors()}

    fresh = MethodProgram(DOMAIN, VOCAB, method, Schedule(), SETTINGS, load_demos(DOMAIN, "none"))
    load_whole_program(fresh, path)
    play(program, transcript=tmp_path / "a.jsonl")
    play(fresh, transcript=tmp_path / "b.jsonl")
    a = [(x["tags"]["step"], x["messages"]) for x in read_transcript(tmp_path / "a.jsonl")]
    b = [(x["tags"]["step"], x["messages"]) for x in read_transcript(tmp_path / "b.jsonl")]
    assert a == b and len(a) > 5
    verify = [m for s, m in a if s == "verify_state"]
    assert "Say whether the claimed state is right" in json.dumps(verify[0]) and "(pickup b3)" in json.dumps(verify[0])

    other = MethodProgram(DOMAIN, VOCAB, composed_method("self_correction"), Schedule(), SETTINGS, {})
    with pytest.raises(InputError, match="not a saved program of this method"):
        load_whole_program(other, path)


class DoubleCheck(dspy.Signature):
    """Check once more that the action is feasible, given the state the validator computed."""

    current_state: list[str] = dspy.InputField(desc="the state before the action")
    action: str = dspy.InputField(desc="the action of this step")
    resulting_state: list[str] = dspy.InputField(desc="the state the validator says the action reaches")
    feasible: bool = dspy.OutputField(desc="true if the action is feasible")
    reason: str = dspy.OutputField(desc="one sentence: why, or 'ok'")


def test_a_new_step_is_a_signature_and_a_registration(tmp_path):
    if "double_check" not in STEPS:
        register_step("double_check", signature=DoubleCheck)
    path = tmp_path / "with_double_check.yaml"
    path.write_text("name: with_double_check\nsteps: [verify_state, double_check, check_goal]\ndemos: none\n")
    method = load_method(path)
    oracle = Oracle(DOMAIN, {PROBLEM.text: TASK})
    seen = []

    def answer(step, x):
        if step == "double_check":
            seen.append(x)
            ok = TASK.parse_action(x["action"]).applicable(frozenset(x["current_state"]))
            return {"feasible": ok, "reason": "ok" if ok else "no"}
        return oracle(step, x)

    program = MethodProgram(DOMAIN, VOCAB, method, Schedule(), SETTINGS, {})
    assert "check_double_check.predict" in {n for n, _ in program.named_predictors()}
    res, _ = play(program, answer)
    assert seen and all("resulting_state" in x for x in seen)  # fed by verify_state's output
    assert score_episode(TASK, res.plan, res.steps, res.prefixes, res.translation).success


@pytest.mark.parametrize("steps, step, field", [
    ("[diff_states, invert_action, verdict, check_goal]", "diff_states", "inverted_state"),
    ("[invert_action, diff_states, verdict, check_goal]", "invert_action", "resulting_state"),
])
def test_unworkable_methods_fail_at_load_naming_file_step_and_field(tmp_path, steps, step, field):
    conf = tmp_path / "conf" / "method"
    conf.mkdir(parents=True)
    (conf / "broken.yaml").write_text(f"name: broken\nsteps: {steps}\n")
    with pytest.raises(InputError) as info:
        load_method(conf / "broken.yaml")
    assert f"step {step}: reads {field!r}" in str(info.value)
    # through ip-run: one line, exit 2, the file named
    p = subprocess.run([str(BIN / "ip-run"), f"hydra.searchpath=[file://{tmp_path / 'conf'}]", "method=broken",
                        f"hydra.run.dir={tmp_path / 'run'}"], capture_output=True, text=True, timeout=600,
                       env={**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"})
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip()
    assert err.count("\n") == 0 and "broken.yaml" in err and step in err and field in err
    assert not (tmp_path / "run" / "episodes.jsonl").exists()


def test_the_planner_claim_feeds_invert_action_only_when_bound(tmp_path):
    method = MethodConfig(name="claim_ablation", demos="none", steps=[
        {"invert_action": {"inputs": {"resulting_state": "claimed_state"}}}, "diff_states", "verdict_computed",
        "check_goal"])
    res, eng = play(MethodProgram(DOMAIN, VOCAB, method, Schedule(), SETTINGS, {}))
    inverts = [x for s, x, _ in eng.calls if s == "invert_action"]
    assert inverts and score_episode(TASK, res.plan, res.steps, res.prefixes, res.translation).success


@pytest.mark.parametrize("steps, verifies", [
    (["verify_state", {"verify_state": {"as": "recheck"}}, "invert_action", "diff_states", "verdict", "check_goal"], 2),
    (["standard_validate", "verify_state", "invert_action", "diff_states", "verdict", "check_goal"], 1),
])
def test_twice_and_mixed_methods_run_end_to_end(steps, verifies):
    method = MethodConfig(name="mixed", demos="none", steps=steps)
    program = MethodProgram(DOMAIN, VOCAB, method, Schedule(), SETTINGS, {})
    names = {n for n, _ in program.named_predictors()}
    assert all(f"check_{e.alias}.predict" in names for e in method.entries if e.spec.kind == "model")
    res, eng = play(program)
    called = [s for s, _, _ in eng.calls]
    assert called.count("verdict") > 0 and called.count("verify_state") == verifies * called.count("verdict")
    if verifies == 1:
        assert called.count("standard_validate") == called.count("verdict")
    assert score_episode(TASK, res.plan, res.steps, res.prefixes, res.translation).success


def test_the_program_never_receives_the_true_task():
    params = inspect.signature(MethodProgram.forward).parameters
    assert not {"true_task", "task", "problem"} & set(params)
    # the only Task-typed inputs are the given PDDL (translate=false) and the rule-based check's task
    assert {p for p in params if "task" in p} == {"task_text", "given_task", "external_task"}


def test_one_plan_simulation_routine():
    """Plans are simulated in one place, Task.simulate: no other code folds a plan's actions over a state
    (`state = action.apply(state)`, or states appended from applications)."""
    import re

    fold = re.compile(r"\b(\w+) = \w+\.apply\(\1\)|\.append\(\w+\.apply\(\w+\[-1\]\)\)")
    found = []
    for path in [*REPO_ROOT.glob("ip_runtime/**/*.py"), *REPO_ROOT.glob("pipelines/*.py")]:
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if fold.search(line):
                found.append(f"{path.relative_to(REPO_ROOT)}:{i}")
    assert len(found) == 1 and found[0].startswith("ip_runtime/sim/task.py:"), found
    text = (REPO_ROOT / "ip_runtime/sim/task.py").read_text()
    line = int(found[0].split(":")[1])
    assert "def simulate(" in "\n".join(text.splitlines()[line - 15:line])
