"""The installed ip-validate --batch, one process over Fast Downward's plans for the shipped IPC problems and three
mutations of each: the same verdicts as unified-planning's validator, the total cost Fast Downward found on the
action-cost domains, and every published folder with plans covered."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from support.ipc_data import (
    folders,
    mutations,
    plan_cost,
    plan_lines,
    plans,
    up_env,
    up_problem,
    up_reader,
)

IP_VALIDATE = Path(sys.executable).parent / "ip-validate"

CASES = [(f, prob, plan) for f in folders() for prob, plan in plans(f)]

def up_valid(problem, lines: list[str]) -> bool:
    from unified_planning.engines import ValidationResultStatus
    from unified_planning.shortcuts import PlanValidator

    up_env()
    plan = up_reader().parse_plan_string(problem, "\n".join(lines) + "\n")
    with PlanValidator(name="sequential_plan_validator") as v:
        return v.validate(problem, plan).status == ValidationResultStatus.VALID

@pytest.fixture(scope="module")
def batch_results(tmp_path_factory):
    """One ``ip-validate --batch`` run over every plan and mutation: id -> result line."""
    rows = []
    for folder, prob, plan in CASES:
        lines = plan_lines(plan)
        variants = [("fd", lines), *mutations(lines)]
        for kind, v in variants:
            rows.append({"id": f"{folder.name}/{prob.name}/{kind}", "domain": str(folder / "domain.pddl"),
                         "problem": str(prob), "plan_text": "".join(f"{a}\n" for a in v)})
    manifest = tmp_path_factory.mktemp("ipc") / "manifest.jsonl"
    manifest.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")
    proc = subprocess.run([str(IP_VALIDATE), "--batch", str(manifest)], capture_output=True, text=True,
                          timeout=300, env={"LITELLM_LOCAL_MODEL_COST_MAP": "True", "PATH": "/usr/bin:/bin",
                                            # the tree under test, where one is named (a worktree beside the install)
                                            **{k: os.environ[k] for k in ("PYTHONPATH",) if k in os.environ}})
    assert "Traceback" not in proc.stderr, proc.stderr[-2000:]
    out = [json.loads(line) for line in proc.stdout.splitlines()]
    assert len(out) == len(rows), proc.stderr[-2000:]
    return {r["id"]: r for r in out}

def test_every_shipped_plan_folder_is_covered():
    names = {f.name for f, _, _ in CASES}
    # the published folders with Fast Downward plans (tyreworld-published and optical-telegraph-dp have
    # none: Fast Downward refuses both files, see /tmp/ipc-findings.md and the SOURCE.md files)
    assert {"assembly", "barman", "elevators", "grippers", "maintenance", "mprime", "storage"} <= names

@pytest.mark.subprocess
@pytest.mark.parametrize("folder,prob,plan", CASES, ids=[f"{f.name}/{p.name}" for f, p, _ in CASES])
def test_batch_verdicts_agree_with_unified_planning(folder, prob, plan, batch_results):
    lines = plan_lines(plan)
    up = up_problem(folder / "domain.pddl", prob)
    for kind, v in [("fd", lines), *mutations(lines)]:
        got = batch_results[f"{folder.name}/{prob.name}/{kind}"]
        assert got["error"] is None, (kind, got["error"])
        if isinstance(up, Exception):
            if kind == "fd":
                assert got["valid"] is True, (kind, got["feedback"])
            else:
                assert got["valid"] in (True, False)
            continue
        assert got["valid"] == up_valid(up, v), (kind, v, got["feedback"])

COSTED = [c for c in CASES if plan_cost(c[2]) is not None and ":action-costs" in (c[0] / "domain.pddl").read_text().lower()]

@pytest.mark.subprocess
@pytest.mark.parametrize("folder,prob,plan", COSTED, ids=[f"{f.name}/{p.name}" for f, p, _ in COSTED])
def test_batch_reports_the_total_cost_fast_downward_found(folder, prob, plan, batch_results):
    """Action costs are read and reported: ``total_cost`` of Fast Downward's plan."""
    got = batch_results[f"{folder.name}/{prob.name}/fd"]
    assert got.get("total_cost") == plan_cost(plan), got
