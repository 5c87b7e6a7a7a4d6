"""A PlanBench-style results file converted to an ip-verify manifest by scripts/planbench_manifest.py, judged by the
installed ip-verify, and compared with the file's own VAL verdicts: every plan agrees."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from support.configs import REPO_ROOT

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest

from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate

REPO = REPO_ROOT

BIN = Path(sys.executable).parent

ENV = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}

@pytest.mark.subprocess
def test_a_planbench_style_file_is_converted_judged_and_compared(tmp_path):
    d = load_domain("blocksworld")
    inst = tmp_path / "instances" / "generated_basic"
    inst.mkdir(parents=True)
    items = []
    for k, p in enumerate(generate(d, 4, 3, seed=11), start=1):
        (inst / f"instance-{k}.pddl").write_text(p.pddl)
        plans = {"ok": list(p.plan), "bad": list(p.plan)[1:], "none": None}
        kind = list(plans)[k - 1]
        plan = plans[kind]
        items.append({"instance_id": k, "query": f"task {k}", "extracted_llm_plan": None if plan is None else
                      "\n".join(plan) + "\n", "llm_correct": kind == "ok"})
    results = tmp_path / "task_1_plan_generation.json"
    results.write_text(json.dumps({"task": "task_1_plan_generation", "engine": "x", "instances": items}))
    manifest = tmp_path / "bw.jsonl"
    conv = [sys.executable, str(REPO / "scripts" / "planbench_manifest.py")]
    p = subprocess.run([*conv, str(results), "--instances", str(inst), "--domain", str(d.pddl_path),
                        "--out", str(manifest)], capture_output=True, text=True, env=ENV)
    assert p.returncode == 0, p.stderr
    rows = [json.loads(x) for x in manifest.read_text().splitlines()]
    assert [r["id"] for r in rows] == ["1", "2", "3"] and rows[0]["task_text"] == "task 1"
    run_dir = tmp_path / "v"
    v = subprocess.run([str(BIN / "ip-verify"), f"plans={manifest}", "method=external_validator",
                        f"hydra.run.dir={run_dir}", "progress=false"], capture_output=True, text=True, env=ENV,
                       timeout=300)
    assert v.returncode == 0, v.stderr
    c = subprocess.run([*conv, "--compare", str(run_dir / "verifications.jsonl"), f"{manifest}.val.jsonl"],
                       capture_output=True, text=True, env=ENV)
    assert c.returncode == 0 and "3 plans: accepted == VAL on 3 (100.0 %)" in c.stdout, c.stdout + c.stderr
