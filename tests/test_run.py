"""ip-run: every method and domain config composes and runs an episode; records, resume, workers, CLI errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import pytest

from ip_runtime.cli.run import CONF_DIR
from ip_runtime.domains import load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.generators import read_problem_set
from ip_runtime.lm import read_transcript
from ip_runtime.records.episode import EpisodeRecord, read_jsonl
from ip_runtime.run.job import run, settings_from
from support.configs import METHODS, composed
from support.scripted import oracle_factory

DOMAINS = sorted(p.stem for p in (CONF_DIR / "domain").glob("*.yaml"))
BIN = Path(sys.executable).parent
REQUIRED = {"domain", "n", "problem_id", "seed", "method", "model", "success", "validator_accepted", "attempts",
            "plan", "steps", "lm_calls", "prompt_tokens", "completion_tokens", "wall_s", "error", "domain_file",
            "problem_file"}


def independent_verdict(run_dir: Path, rec: dict) -> bool:
    """Simulate the recorded plan on the recorded problem files, without the runner's code path."""
    from ip_runtime.sim.model import Task

    task = Task.load(run_dir / rec["domain_file"], run_dir / rec["problem_file"])
    state = task.init
    for a in rec["plan"]:
        ga = task.parse_action(a)
        if not ga.applicable(state):
            return False
        state = ga.apply(state)
    return task.is_goal(state)


@pytest.mark.parametrize("method", METHODS)
def test_every_method_composes_and_runs_one_episode(method, tmp_path):
    cfg = composed([f"method={method}", "count=1", f"run_dir={tmp_path}"])
    summary = run(cfg, lm_factory=oracle_factory("blocksworld"))
    recs = list(read_jsonl(tmp_path / "episodes.jsonl"))
    assert len(recs) == 1 and REQUIRED <= set(recs[0])
    rec = recs[0]
    assert rec["error"] is None and rec["success"] is True and rec["method"] == method
    assert rec["success"] == independent_verdict(tmp_path, rec)
    assert rec["lm_calls"] > 0 and rec["prompt_tokens"] > 0
    assert (tmp_path / rec["problem_file"]).is_file() and (tmp_path / rec["domain_file"]).is_file()
    assert json.loads((tmp_path / "summary.json").read_text())["rows"][0]["method"] == method
    assert summary.rows[0].success_rate == 1.0
    assert read_problem_set(load_domain("blocksworld"), tmp_path / "problems")[0].problem_id == "p01"


@pytest.mark.parametrize("domain", DOMAINS)
def test_every_domain_composes_and_runs_one_episode(domain, tmp_path):
    cfg = composed([f"domain={domain}", "count=1", f"run_dir={tmp_path}"])
    run(cfg, lm_factory=oracle_factory(domain))
    (rec,) = list(read_jsonl(tmp_path / "episodes.jsonl"))
    assert rec["domain"] == domain and rec["success"] and rec["success"] == independent_verdict(tmp_path, rec)
    EpisodeRecord.model_validate(rec)


def test_inverse_answers_in_the_transcript_are_typed_fields(tmp_path):
    run(composed(["count=1", f"run_dir={tmp_path}"]), lm_factory=oracle_factory("blocksworld"))
    lines = read_transcript(tmp_path / "transcripts.jsonl")
    by_step = {}
    for line in lines:
        by_step.setdefault(line["tags"]["step"], []).append(json.loads(line["response"]))
        assert line["tags"]["episode"].startswith("blocksworld/n3/p01/inverse_prompt/")
    inv = by_step["invert_action"][0]
    assert isinstance(inv["inverse_action"], str) and isinstance(inv["inverted_state"], list)
    assert isinstance(by_step["diff_states"][0]["difference"], list)


def test_resume_skips_finished_episodes_and_workers_run_concurrently(tmp_path):
    factory = oracle_factory("blocksworld", count=3)
    cfg = composed(["count=3", "workers=2", f"run_dir={tmp_path}", "method=external_validator"])
    s1 = run(cfg, lm_factory=factory)
    assert s1.done == 3 and s1.skipped == 0
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines(keepends=True)
    # a kill mid-episode: the last record never landed, and a torn line was left behind
    (tmp_path / "episodes.jsonl").write_text("".join(lines[:2]) + lines[2][:25])
    s2 = run(cfg, lm_factory=factory)
    assert s2.done == 1 and s2.skipped == 2
    recs = list(read_jsonl(tmp_path / "episodes.jsonl"))
    assert sorted(r["problem_id"] for r in recs) == ["p01", "p02", "p03"]
    s3 = run(cfg, lm_factory=factory)
    assert s3.done == 0 and len(list(read_jsonl(tmp_path / "episodes.jsonl"))) == 3


def test_resume_refuses_a_run_dir_of_another_config(tmp_path):
    factory = oracle_factory("blocksworld", count=2)
    run(composed(["count=1", f"run_dir={tmp_path}", "method=external_validator"]), lm_factory=factory)
    # more problems, more workers: the same experiment, resumed
    s = run(composed(["count=2", "workers=2", f"run_dir={tmp_path}", "method=external_validator"]), lm_factory=factory)
    assert s.done == 1 and s.skipped == 1
    # another refinement budget would silently mix results: refused, naming the file
    with pytest.raises(InputError, match="another config"):
        run(composed(["count=2", "max_refinements=3", f"run_dir={tmp_path}", "method=external_validator"]),
            lm_factory=factory)


def test_translate_false_and_execute_false(tmp_path):
    cfg = composed(["count=1", f"run_dir={tmp_path}", "translate=false", "execute=false", "method=self_correction"])
    run(cfg, lm_factory=oracle_factory("blocksworld"))
    (rec,) = list(read_jsonl(tmp_path / "episodes.jsonl"))
    assert rec["success"] and rec["translation_ok"] is None


def test_typos_fail_loudly():
    with pytest.raises(InputError, match="cont: unknown key"):
        settings_from(composed(["+cont=3"]))
    with pytest.raises(InputError, match="method.difference"):
        settings_from(composed(["method.difference=guess"]))
    with pytest.raises(InputError, match="self_correction.yaml: step verify_state: the step chain must end in"):
        settings_from(composed(["method=self_correction", "method.steps=[verify_state]"]))
    with pytest.raises(InputError, match="unknown step 'verfy_state'"):
        settings_from(composed(["method=self_correction", "method.steps=[verfy_state,verdict]"]))


@pytest.mark.parametrize("args, message", [
    (["cont=3"], "cont"),
    (["method=nosuch"], "nosuch"),
    (["n=three"], "n:"),
])
def test_cli_errors_are_one_line_exit_2(args, message, tmp_path):
    p = subprocess.run([str(BIN / "ip-run"), *args, f"hydra.run.dir={tmp_path}"], capture_output=True, text=True,
                       timeout=600, env={**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"})
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ip-run: error:") and message in err[0] and "Traceback" not in p.stderr


def test_config_hash_follows_a_saved_programs_content(tmp_path):
    from ip_runtime.run.job import config_hash

    prog = tmp_path / "verify.json"
    prog.write_text('{"a": 1}')
    s = settings_from(composed([f"+method.programs.verify_state={prog}"]))
    h1 = config_hash(s, 1)
    assert config_hash(s, 1) == h1 and config_hash(s, 2) != h1  # the domain version counts too
    prog.write_text('{"a": 2}')
    assert config_hash(s, 1) != h1


def test_a_missing_key_fails_before_anything_is_written(tmp_path, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with pytest.raises(InputError, match="OPENAI_API_KEY"):
        run(composed(["lm=openai", f"run_dir={tmp_path}"]))
    assert list(tmp_path.iterdir()) == []
