"""Helpers shared by several test modules."""

from __future__ import annotations

import os
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.sim.model import ProblemModel
from pipelines.steps import TypedStep


DOMAIN = load_domain("blocksworld")

PROBLEMS = generate(DOMAIN, 3, 3, 5)

def _task(state, goal):
    pos = [g for g in goal if not g.startswith("(not ")]
    neg = [g[5:-1] for g in goal if g.startswith("(not ")]
    return DOMAIN.task(ProblemModel.parse(DOMAIN.problem_pddl("t", 3, list(state), pos, neg)))

def StateVerifier(*args, **kw):
    return TypedStep("verify_state", *args, **kw)
