"""ip-verify as an installed command: a bad manifest line, a refused setting or a repeated id is one line on stderr and
exit 2 before any model call; a judged run writes its summary and viewer, and ip-report's verification tables match the
records; with the embedded model (InversePrompt) every record is complete beside the simulator's truth."""

from __future__ import annotations

import json
import os
import subprocess

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
from support.verify import (
    BIN,
    ENV,
    _cli,
    blocksworld_corpus,
    composed,
    factory,
    records,
)

from ip_runtime.core.errors import InputError
from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.records.episode import read_jsonl
from ip_runtime.verify import run


@pytest.mark.subprocess
@pytest.mark.parametrize("line, field", [
    ('{"id": "a", "domain": "blocksworld", "problem": "p.pddl"}', "plan, plan_text"),
    ('{"id": "a", "domain": "blocksworld", "problem": "missing.pddl", "plan_text": ""}', "problem"),
    ('{"id": "a", "domain": "blocksworld", "problem": "p.pddl", "plan_text": "(fly b1)"}', "plan_text"),
    ('{"id": "a", "domain": "blocksworld", "problem": "p.pddl", "plan_text": "", "colour": 1}', "'colour'"),
    ('{"id": "a", "domain": "nowhere/d.pddl", "problem": "p.pddl", "plan_text": ""}', "domain"),
    ('not json', "not a JSON line"),
    ('{"id": "a", "domain": "blocksworld", "problem": "p.pddl", "plan_text": "", "names": {"objects": [1]}}', "names"),
])
def test_a_bad_manifest_line_is_one_line_and_exit_2_before_any_model_call(tmp_path, line, field):
    d = load_domain("blocksworld")
    (tmp_path / "p.pddl").write_text(generate(d, 3, 1, seed=1)[0].pddl)
    good = '{"id": "ok", "domain": "blocksworld", "problem": "p.pddl", "plan_text": "(pickup b1)"}'
    manifest = tmp_path / "m.jsonl"
    manifest.write_text(good + "\n" + line + "\n")
    calls = []
    with pytest.raises(InputError) as exc:  # (an unknown action is bad input with verify.unreadable=error)
        run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={tmp_path / 'r'}", "progress=false",
                      "verify.unreadable=error"]), lm_factory=factory(lambda step, x: calls.append(step)))
    msg = str(exc.value)
    assert f"{manifest}:2: " in msg and field in msg and "\n" not in msg, msg
    assert calls == [] and not (tmp_path / "r" / "verifications.jsonl").exists()
    p = _cli([f"plans={manifest}", "method=external_validator", f"hydra.run.dir={tmp_path / 'c'}",
              "verify.unreadable=error"], tmp_path)
    assert p.returncode == 2 and p.stdout == ""
    errors = [ln for ln in p.stderr.splitlines() if "error" in ln]
    assert len(errors) == 1 and f"{manifest}:2: " in errors[0] and "Traceback" not in p.stderr, p.stderr

@pytest.mark.subprocess
def test_cli_refusals_and_a_duplicate_id(tmp_path):
    d = load_domain("blocksworld")
    (tmp_path / "p.pddl").write_text(generate(d, 3, 1, seed=1)[0].pddl)
    m = tmp_path / "m.jsonl"
    m.write_text('{"id": "a", "domain": "blocksworld", "problem": "p.pddl", "plan_text": ""}\n' * 2)
    cases = [
        (["plans=" + str(m), "method=no_validator"], "method no_validator has no validator"),
        (["plans=" + str(m), "method=llm_plus_p"], "method llm_plus_p has no validator"),
        (["method=external_validator"], "plans: give plans="),
        (["plans=" + str(m), "method=external_validator", "verify.claims=recorded"], "needs plans=<ip-run run dir>"),
        (["plans=" + str(m), "method=external_validator", "verify.claims=bogus"], "verify.claims"),
        (["plans=" + str(m), "method=external_validator"], "m.jsonl:2: id: 'a' repeats line 1"),
        (["plans=" + str(tmp_path / "none.jsonl"), "method=external_validator"], "no such file"),
    ]
    for args, want in cases:
        p = _cli([*args, f"hydra.run.dir={tmp_path / 'c'}"], tmp_path)
        assert p.returncode == 2 and want in p.stderr and len(p.stderr.strip().splitlines()) == 1, (args, p.stderr)

@pytest.mark.subprocess
def test_the_cli_judges_and_the_report_counts_match_the_records(tmp_path):
    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    run_dir = tmp_path / "r"
    p = _cli([f"plans={manifest}", "method=external_validator", f"hydra.run.dir={run_dir}", "progress=false"], tmp_path)
    assert p.returncode == 0, p.stderr
    assert (run_dir / ".hydra" / "config.yaml").is_file() and (run_dir / "view.html").is_file()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["done"] == len(known) and summary["rows"][0]["agree"] == len(known)
    rep = subprocess.run([str(BIN / "ip-report"), str(run_dir)], capture_output=True, text=True, env=ENV, timeout=300)
    assert rep.returncode == 0, rep.stderr
    assert "Plans: the validator against the simulator" in rep.stdout
    import csv

    rows = list(csv.DictReader((run_dir / "verify_plans.csv").open()))
    recs = records(run_dir)
    invalid = sum(not r.valid for r in recs.values())
    assert rows[0]["plans"] == str(len(recs)) and rows[0]["true_reject"] == str(invalid)
    assert rows[0]["false_accept"] == rows[0]["false_reject"] == "0"
    # the viewer shows each verified plan like an attempt, the validator beside the simulator
    page = (run_dir / "view.html").read_text()
    assert "Verified plans: the validator against the simulator" in page
    detail = (run_dir / "view_files" / "e" / "0.js").read_text()
    assert '"verification":{' in detail and '"applicable":' in detail



@pytest.mark.model
@pytest.mark.subprocess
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
