"""A blocksworld episode with a choice at its start, for the tests of the planning loop's chains, votes, critics,
proposals, search, memory and method configs (tests/pipelines): `PROBLEM` (n=3, a start allowing two actions), its
`TASK`, `VOCAB` and optimal `PLAN`; `IP`, InversePrompt's step chain; `play`, which runs a `MethodConfig` on it with a
scripted answer and returns the result, the engine, the score and every call's (step, seed, temperature); and
`wrong_state`, a claimed state the validator must reject."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import dspy

from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.planning.planner import optimal_plan
from ip_runtime.scoring import score_episode
from pipelines.config import MethodConfig, Schedule
from pipelines.program import MethodProgram, ProgramSettings
from signatures import vocabulary
from support.scripted import scripted_lm

DOMAIN = load_domain("blocksworld")

# a problem whose start allows two actions (a detour beside the optimal first step)
PROBLEM = next(p for p in generate(DOMAIN, 3, 8, 0)
               if sum(a.applicable(p.task(DOMAIN).init) for a in p.task(DOMAIN).ground_actions) >= 2)

TASK = PROBLEM.task(DOMAIN)

VOCAB = vocabulary(DOMAIN, 3)

PLAN = optimal_plan(TASK)

IP = ["verify_state", "invert_action", "diff_states", "verdict", "check_goal"]

def settings(refinements: int = 0) -> ProgramSettings:
    return ProgramSettings(max_refinements=refinements, translate=True, translation_attempts=1, execute=False,
                           max_tokens=None)

def play(method: MethodConfig, answer, refinements: int = 0):
    program = MethodProgram(DOMAIN, VOCAB, method, Schedule(), settings(refinements), {})
    lm, eng = scripted_lm(answer)
    seeds: list[tuple[str, int | None, float | None]] = []
    complete = eng.complete

    def seen(request):
        from ip_runtime.lm import current_tags

        seeds.append((current_tags().get("step", "?"), request.config.seed, request.config.temperature))
        return complete(request)

    eng.complete = seen
    lm.kwargs["seed"] = 0
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()):
        res = program(PROBLEM.text, max_steps=12, problem_id=PROBLEM.problem_id, external_task=TASK)
    score = score_episode(TASK, res.plan, res.steps, res.prefixes, res.translation)
    return res, eng, score, seeds

def wrong_state(x: dict) -> list[str]:
    """A claimed state the validator must reject: the state before the step, unchanged."""
    return sorted(x["current_state"])
