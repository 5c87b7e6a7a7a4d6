"""`signatures.types`: whole-plan answers parse into typed `PlannedStep` models."""

from __future__ import annotations

import json

import dspy

import signatures as S
from ip_runtime.domains import load_domain


def test_whole_plan_steps_are_typed_models():
    v = S.vocabulary(load_domain("blocksworld"), 3)
    sig = S.constrained(S.PlanWhole, v)
    out = dspy.JSONAdapter().parse(sig, json.dumps({"plan": [{"action": "(pickup b1)", "state": ["(holding b1)"]}]}))
    assert isinstance(out["plan"][0], S.PlannedStep) and out["plan"][0].action == "(pickup b1)"
