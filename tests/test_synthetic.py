"""lm=synthetic: a model of known fallibility, answering through the real adapter path (no test double).

Every run here goes through `ip_runtime.run.job.run` with `build_lm(cfg.lm)`, as `ip-run` does, so the
synthetic model's answers are parsed by the project's adapter and land in the records and transcripts.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from support.configs import PAPER_METHODS, composed

from ip_runtime.lm import LMConfigError, build_lm, read_transcript
from ip_runtime.lm.synthetic import ERROR_KINDS, label, parse_label
from ip_runtime.records.episode import read_jsonl
from ip_runtime.run.job import config_hash, run, settings_from

ROOT = Path(__file__).resolve().parents[1]


def records(run_dir: Path) -> list[dict]:
    return [json.loads(json.dumps(r)) for r in read_jsonl(run_dir / "episodes.jsonl")]


def _stable(rec: dict) -> dict:
    return {k: v for k, v in rec.items() if k not in ("wall_s",)}


@pytest.mark.parametrize("method", PAPER_METHODS)
def test_a_perfect_synthetic_model_solves_every_episode_through_the_adapter(method, tmp_path):
    cfg = composed(["lm=synthetic", f"method={method}", "count=2", f"run_dir={tmp_path}", "progress=false"])
    summary = run(cfg)
    recs = records(tmp_path)
    expected = label({k: 0 for k in ERROR_KINDS})
    assert len(recs) == 2 and all(r["success"] and r["error"] is None for r in recs)
    assert {r["model"] for r in recs} == {expected} and summary.rows[0].model == expected
    assert all(r["translation_ok"] for r in recs) and all(r["attempts"] == 1 for r in recs)
    lines = read_transcript(tmp_path / "transcripts.jsonl")
    assert lines and {ln["model"] for ln in lines} == {expected}
    assert all(json.loads(ln["response"]) for ln in lines)  # JSON the adapter parsed, not a shortcut
    if method != "no_validator":
        assert all(s["verdict"] is True for r in recs for s in r["steps"])
    assert (tmp_path / "view.html").is_file() and expected in (tmp_path / "view.html").read_text(encoding="utf-8")


def test_the_rates_name_the_model_and_change_the_config_hash():
    zero = settings_from(composed(["lm=synthetic"]))
    some = settings_from(composed(["lm=synthetic", "lm.errors.false_accept=0.1", "lm.errors.state=0.25"]))
    assert zero.lm["model"] == label({}) and parse_label(some.lm["model"])["false_accept"] == 0.1
    assert parse_label(some.lm["model"])["state"] == 0.25 and parse_label(some.lm["model"])["translation"] == 0
    assert config_hash(zero) != config_hash(some)
    assert settings_from(composed([])).lm["backend"] == "embedded"  # never the default
    with pytest.raises(LMConfigError, match="lm.errors"):
        build_lm({**some.lm, "model": "synthetic(false_accept=0.5)"})
    with pytest.raises(LMConfigError, match="lm=synthetic"):
        build_lm({**settings_from(composed([])).lm, "model": label({})})  # a real backend cannot take the name
    with pytest.raises(LMConfigError, match="inapplicable"):
        build_lm({**some.lm, "errors": {"inapplicable": 0.7, "detour": 0.6}})


def test_reruns_and_threads_reproduce_every_answer(tmp_path):
    rates = ["lm.errors.state=0.3", "lm.errors.inapplicable=0.1", "lm.errors.false_accept=0.2",
             "lm.errors.false_reject=0.1", "lm.errors.inverse=0.1", "lm.errors.difference=0.1",
             "lm.errors.translation=0.2"]
    runs = []
    for name, workers in (("a", 1), ("b", 1), ("c", 3)):
        d = tmp_path / name
        run(composed(["lm=synthetic", *rates, "count=4", f"workers={workers}", f"run_dir={d}", "progress=false"]))
        runs.append(d)
    first = sorted((_stable(r) for r in records(runs[0])), key=lambda r: r["key"])
    assert any(not r["success"] for r in first) or any(r["attempts"] > 1 for r in first)  # it did err
    for d in runs[1:]:
        assert sorted((_stable(r) for r in records(d)), key=lambda r: r["key"]) == first

    def answers(d: Path) -> list:
        return sorted((json.dumps(ln["tags"], sort_keys=True), ln["response"])
                      for ln in read_transcript(d / "transcripts.jsonl"))

    assert answers(runs[0]) == answers(runs[2])


def test_a_sweep_over_a_rate_is_one_job_per_rate(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
    out = subprocess.run([sys.executable, "-m", "ip_runtime.cli.run", "-m", "lm=synthetic",
                          "lm.errors.false_accept=0,0.3", "count=1", "progress=false",
                          f"hydra.sweep.dir={tmp_path}"], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    models = sorted(r["model"] for d in sorted(tmp_path.glob("[0-9]*")) for r in records(d))
    assert [parse_label(m)["false_accept"] for m in models] == [0.0, 0.3]


# ----------------------------------------------------------------------------- the measurement, checked
from bench_synthetic import KINDS, campaign, measure, wilson  # noqa: E402

from ip_runtime.report.calibration import true_state_confusion  # noqa: E402
from ip_runtime.report.render import render_markdown  # noqa: E402
from ip_runtime.report.tables import build_report, load_records  # noqa: E402

RATES = {"translation": 0.25, "inapplicable": 0.15, "detour": 0.2, "state": 0.15, "false_accept": 0.25,
         "false_reject": 0.1, "inverse": 0.15, "difference": 0.15}


def test_rates_recomputed_from_the_records_match_the_configured_ones(tmp_path):
    dirs = campaign(tmp_path / "checked", 10, RATES, ("self_correction", "inverse_prompt"))
    dirs += campaign(tmp_path / "planned", 60, RATES, ("no_validator",))  # one pass each: translations are cheap
    counts = measure(dirs)
    for kind in KINDS:
        k, n = counts[kind]
        lo, hi = wilson(k, n)
        assert n >= 40, (kind, counts[kind])  # enough opportunities to tell a rate
        assert lo <= RATES[kind] <= hi, (kind, k, n, (lo, hi))
        # and the check has power: a rate 0.15 off the configured one falls outside (0 or 1 clipped)
        off = min(1.0, RATES[kind] + 0.15) if RATES[kind] < 0.5 else RATES[kind] - 0.15
        assert not lo <= off <= hi, (kind, "the interval is too wide to tell", (lo, hi))


def test_the_report_shows_the_validators_configured_error_rates(tmp_path):
    """Only a planner that proposes inapplicable actions, and validators that err at known rates: on the steps
    judged from the true state, the report's false-accept and false-reject rates are the configured ones, and
    Table II is exact for the perfect validator."""
    rates = {"inapplicable": 0.3, "false_accept": 0.2, "false_reject": 0.1}
    dirs = campaign(tmp_path / "err", 12, rates, ("self_correction", "inverse_prompt"))
    perfect = campaign(tmp_path / "perfect", 6, {"inapplicable": 0.3, "state": 0.2}, ("inverse_prompt",))
    for s in true_state_confusion(load_records(dirs)):
        for rate, want in ((s.false_accept_rate, 0.2), (s.false_reject_rate, 0.1)):
            lo, hi = rate.interval
            assert rate.n >= 40 and lo <= want <= hi, (s.method, rate, want)
    rep = build_report(load_records(perfect))
    acc = next(c for c in rep.accuracy if c.scenario is None)
    assert acc.fp == acc.fn == 0 and acc.accuracy.k == acc.m  # accepted exactly when the plan succeeded
    rep.true_state_steps = true_state_confusion(load_records(dirs))
    md = render_markdown(rep)
    assert "judged from the true state" not in md or "synthetic(" in md


def test_a_perfect_validator_with_ten_refinements_is_never_below_no_validator(tmp_path):
    """The issue's check, and the study's figure: at several planner error rates, InversePrompt with a perfect
    validator (and the default 10 refinements) succeeds at least as often as no validator in every cell."""
    from ip_runtime.report.render import write_report
    from ip_runtime.report.study import STUDY_PNG, study_points

    dirs = []
    for p in (0.1, 0.2, 0.3):
        dirs += campaign(tmp_path / f"p{p}", 8, {"inapplicable": p, "state": p},
                         ("no_validator", "inverse_prompt"))
    rep = build_report(load_records(dirs))
    success = {(c.model, c.method): c.success for c in rep.success if c.scenario is None}
    assert len(rep.models) == 3
    gaps = []
    for model in rep.models:
        ip, nv = success[(model, "inverse_prompt")], success[(model, "no_validator")]
        assert ip.n == nv.n == 8 and ip.k >= nv.k, (model, ip, nv)
        gaps.append(ip.k - nv.k)
    assert max(gaps) > 0  # the planner erred enough for the validator to matter
    points = study_points(rep)
    assert sorted({pt.planner for pt in points}) == [0.2, 0.4, 0.6]
    paths = write_report(rep, tmp_path / "report")
    assert paths[STUDY_PNG].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (tmp_path / "report" / "report.md").read_text(encoding="utf-8")
    assert "## Synthetic study" in md and "## Differences in success between methods" in md
