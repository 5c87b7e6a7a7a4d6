"""One blocksworld episode through a MethodProgram with scripted answers, for the program, contract and saved-program
tests: `DOMAIN`, `PROBLEM`, `TASK`, `VOCAB` and `SETTINGS` (three refinements and translation attempts, no execution);
`play`, which runs a program on the problem with an answer (the simulator's oracle by default), writing a transcript if
asked; `composed_method`, a shipped method's config as ip-run builds it."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import dspy

from ip_runtime.domains import load_domain
from ip_runtime.lm import TranscriptWriter
from ip_runtime.planning.generators import generate
from ip_runtime.run.job import settings_from
from pipelines.config import MethodConfig
from pipelines.program import MethodProgram, ProgramSettings
from signatures import vocabulary
from support.configs import composed
from support.scripted import Oracle, scripted_lm

DOMAIN = load_domain("blocksworld")

PROBLEM = generate(DOMAIN, 3, 1, 0)[0]

TASK = PROBLEM.task(DOMAIN)

VOCAB = vocabulary(DOMAIN, 3)

SETTINGS = ProgramSettings(max_refinements=3, translate=True, translation_attempts=3, execute=False, max_tokens=None)

def play(program: MethodProgram, answer=None, transcript: Path | None = None):
    writer = TranscriptWriter(transcript) if transcript else None
    lm, eng = scripted_lm(answer or Oracle(DOMAIN, {PROBLEM.text: TASK}), transcript=writer)
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()):
        res = program(PROBLEM.text, max_steps=12, problem_id=PROBLEM.problem_id, external_task=TASK)
    if writer:
        writer.close()
    return res, eng

def composed_method(name: str) -> MethodConfig:
    return settings_from(composed([f"method={name}"])).method
