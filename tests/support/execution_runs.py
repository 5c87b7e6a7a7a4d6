"""Runs that execute their plans, made once per test module with the simulator's oracle, for the execution, record,
viewer and browser tests: `symbolic_run`, a blocksworld InversePrompt episode on the symbolic runtime whose grasps slip
half of the time, and `arm_run`, an external-validator episode on the PyBullet arm with grasp faults (skipped without
pybullet); `_record` reads a run's one episode record."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest

from ip_runtime.records.episode import read_jsonl
from ip_runtime.run.job import run
from support.configs import composed
from support.scripted import oracle_factory

SLIPPY = ["runtime.fault_rate=0.5", "runtime.fault_actions=[pickup,unstack]"]

@pytest.fixture(scope="module")
def symbolic_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One blocksworld episode executed on the symbolic runtime whose grasps slip half of the time."""
    out = tmp_path_factory.mktemp("exec-symbolic")
    cfg = composed(["count=1", "execute=true", "method=inverse_prompt", "max_refinements=10", *SLIPPY,
                    f"run_dir={out}"])
    run(cfg, lm_factory=oracle_factory("blocksworld"))
    return out

@pytest.fixture(scope="module")
def arm_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("pybullet", reason="the arm runtime needs pybullet")
    out = tmp_path_factory.mktemp("exec-arm")
    cfg = composed(["count=1", "runtime=pybullet", "runtime.grasp_fault_rate=0.5", "execute=true",
                    "method=external_validator", "max_refinements=10", f"run_dir={out}"])
    run(cfg, lm_factory=oracle_factory("blocksworld"))
    return out

def _record(run_dir: Path) -> dict:
    (rec,) = list(read_jsonl(run_dir / "episodes.jsonl"))
    return rec
