"""ip-run with the arm: accepted plans are executed by the simulated Panda, and a slipped grasp observed
from the scene makes the loop re-plan from the observed state."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
pytest.importorskip("pybullet", reason="the arm runtime needs pybullet")

from support.configs import composed  # noqa: E402
from support.scripted import oracle_factory  # noqa: E402
from test_run import independent_verdict  # noqa: E402

from ip_runtime.records.episode import read_jsonl  # noqa: E402
from ip_runtime.run.job import run  # noqa: E402


def test_accepted_plan_runs_on_the_arm(tmp_path):
    cfg = composed(["count=1", "runtime=pybullet", "execute=true", "method=external_validator", f"run_dir={tmp_path}"])
    run(cfg, lm_factory=oracle_factory("blocksworld"))
    (rec,) = list(read_jsonl(tmp_path / "episodes.jsonl"))
    assert rec["error"] is None
    assert rec["success"] and independent_verdict(tmp_path, rec)
    assert rec["execution_replans"] == 0


def test_slipped_grasps_are_seen_and_replanned(tmp_path):
    # every second grasp slips (seeded): the perceived state differs from the plan, so the loop re-plans
    cfg = composed(["count=1", "runtime=pybullet", "runtime.grasp_fault_rate=0.5", "execute=true", "method=external_validator",
                    "max_refinements=10", f"run_dir={tmp_path}"])
    run(cfg, lm_factory=oracle_factory("blocksworld"))
    (rec,) = list(read_jsonl(tmp_path / "episodes.jsonl"))
    assert rec["error"] is None
    assert rec["execution_replans"] >= 1
    assert rec["success"] == independent_verdict(tmp_path, rec)
