"""ip-verify with the real embedded model (SmolLM2-135M through llama.cpp, 1 thread) on three short plans:
the records must be complete, whatever the small model answers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.records.episode import read_jsonl

BIN = Path(sys.executable).parent


def test_inverse_prompt_on_the_embedded_model(tmp_path):
    d = load_domain("blocksworld")
    p = generate(d, 3, 1, seed=2)[0]
    (tmp_path / "p.pddl").write_text(p.pddl)
    plan = list(p.plan)
    plans = {"ref2": plan[:2], "bad": plan[1:3], "empty": []}  # two steps, a broken start, the empty plan
    (tmp_path / "m.jsonl").write_text("".join(
        json.dumps({"id": k, "domain": "blocksworld", "problem": "p.pddl", "plan_text": "\n".join(v),
                    "task_text": p.text}) + "\n" for k, v in plans.items()))
    run_dir = tmp_path / "r"
    proc = subprocess.run(
        [str(BIN / "ip-verify"), f"plans={tmp_path / 'm.jsonl'}", "method=inverse_prompt", "lm.n_threads=1",
         "cache=false", "progress=false", "max_tokens=160", f"hydra.run.dir={run_dir}"],
        capture_output=True, text=True, timeout=1500, env={**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"})
    assert proc.returncode == 0, proc.stderr[-2000:]
    recs = {r["id"]: r for r in read_jsonl(run_dir / "verifications.jsonl")}
    assert set(recs) == set(plans)
    calls = list(read_jsonl(run_dir / "transcripts.jsonl"))
    assert calls and len(calls) == sum(r["lm_calls"] for r in recs.values())
    for ident, r in recs.items():
        assert r["error"] is None, r["error"]
        # a prefix of the reference misses the goal (position 2), its second step cannot start the plan
        assert r["valid"] is False and isinstance(r["accepted"], bool)
        assert r["method"] == "inverse_prompt" and r["model"] and r["key"].startswith("verify/")
        assert r["first_invalid_step"] == {"ref2": 2, "bad": 0, "empty": 0}[ident]
        assert r["prompt_tokens"] > 0 and r["completion_tokens"] > 0 and r["lm_calls"] >= 1
        assert [s["action"] for s in r["steps"]] == plans[ident]
        judged = [s for s in r["steps"] if s["verdict"] is not None]
        assert judged or not plans[ident]
        for s in judged:  # the inverse steps' answers beside the simulator's truth
            assert s["applicable"] is not None and s["claimed_state"] is not None
            assert s["reason"] is not None or s["parse_error"]
        mine = [c for c in calls if c["tags"]["episode"] == r["key"]]
        assert len(mine) == r["lm_calls"]
        assert {c["tags"]["step"] for c in mine} <= {"verify_state", "invert_action", "diff_states", "verdict",
                                                     "check_goal"}
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["done"] == 3 and summary["rows"][0]["lm_calls"] == len(calls)
