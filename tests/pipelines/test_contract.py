"""`pipelines.contract`: the step contract. A new reasoning step is a signature and a registration, and a method file
may use it, its inputs fed by the earlier steps' outputs, in a scripted episode that succeeds."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import dspy
from support.program_episode import DOMAIN, PROBLEM, SETTINGS, TASK, VOCAB, play
from support.scripted import Oracle

from ip_runtime.scoring import score_episode
from pipelines.config import Schedule, load_method
from pipelines.contract import STEPS, register_step
from pipelines.program import MethodProgram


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
