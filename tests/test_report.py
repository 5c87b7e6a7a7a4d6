"""ip-report: figures from hand-written episode records equal values computed by hand."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from ip_runtime.cli.report import main as report_cli
from ip_runtime.core.errors import InputError
from ip_runtime.records.episode import EpisodeRecord, StepRecord, append_jsonl, read_records
from ip_runtime.report.tables import CostRow, Rate, build_report, load_records, order_methods, wilson
from ip_runtime.report.render import fmt_rate, render_markdown

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def rec(domain: str, n: int, i: int, method: str, success: bool, accepted: bool | None, *,
        model: str = "m1", attempts: int = 1, steps: list[StepRecord] | None = None, **kw) -> EpisodeRecord:
    return EpisodeRecord(domain=domain, n=n, problem_id=f"p{i:02d}", seed=0, method=method, model=model,
                         success=success, validator_accepted=accepted, attempts=attempts, plan=[],
                         steps=steps or [], **kw)


def step(verdict: bool | None, applicable: bool | None, correct: bool | None) -> StepRecord:
    return StepRecord(attempt=1, index=0, action="(pickup b1)", verdict=verdict, applicable=applicable,
                      claimed_state_correct=correct)


def fixture_records() -> list[EpisodeRecord]:
    rs: list[EpisodeRecord] = []
    # blocksworld N=3, inverse_prompt: 15/20 solved; verdicts TP=12, FN=3 (solved), TN=2, FP=3 (failed)
    for i in range(20):
        ok = i < 15
        accepted = (i < 12) if ok else (i >= 17)
        rs.append(rec("blocksworld", 3, i, "inverse_prompt", ok, accepted, attempts=1 + i % 3,
                      lm_calls=10, prompt_tokens=100, completion_tokens=20, wall_s=0.5))
    # blocksworld N=3, no_validator: 10/20, no verdicts; attempts always 1
    for i in range(20):
        rs.append(rec("blocksworld", 3, i, "no_validator", i % 2 == 0, None, lm_calls=2, prompt_tokens=50,
                      completion_tokens=10, wall_s=0.1))
    # ballmoving N=4: inverse_prompt 0/10 (all rejected: TN=10), no_validator 5/10
    for i in range(10):
        rs.append(rec("ballmoving", 4, i, "inverse_prompt", False, False, attempts=11, lm_calls=30,
                      prompt_tokens=300, completion_tokens=60, wall_s=1.0, error="boom" if i == 0 else None))
        rs.append(rec("ballmoving", 4, i, "no_validator", i < 5, None, lm_calls=2, prompt_tokens=50,
                      completion_tokens=10, wall_s=0.1))
    # an ablation and self_correction, on one scenario, to check column order
    rs.append(rec("ballmoving", 4, 0, "ip_ablation", True, True))
    rs.append(rec("ballmoving", 4, 0, "self_correction", True, None))
    # per-step confusion on one self_correction episode of blocksworld
    rs.append(rec("blocksworld", 3, 0, "self_correction", False, True, steps=[
        step(True, True, True),  # true accept
        step(True, False, None),  # false accept: not applicable
        step(True, None, None),  # false accept: did not parse
        step(True, True, False),  # false accept: claimed state wrong
        step(False, True, True),  # false reject
        step(False, True, False),  # true reject
        step(False, False, None),  # true reject
        step(None, True, True),  # no verdict: not counted
    ]))
    # a second model
    rs.append(rec("cooking", 3, 0, "inverse_prompt", True, True, model="m2"))
    return rs


@pytest.fixture()
def run_dir(tmp_path: Path) -> Path:
    d = tmp_path / "run"
    (d / "0").mkdir(parents=True)
    (d / "1").mkdir()
    recs = fixture_records()
    half = len(recs) // 2
    for r in recs[:half]:
        append_jsonl(d / "0" / "episodes.jsonl", r)
    for r in recs[half:]:
        append_jsonl(d / "1" / "episodes.jsonl", r)
    # a duplicate of an episode in another job's file, a non-record line and a torn last line
    append_jsonl(d / "1" / "episodes.jsonl", recs[0])
    append_jsonl(d / "1" / "episodes.jsonl", {"not": "a record"})
    with (d / "1" / "episodes.jsonl").open("a") as fh:
        fh.write(recs[1].model_dump_json()[:40])
    return d


def test_wilson_known_values() -> None:
    assert wilson(15, 20) == pytest.approx((0.5313, 0.8881), abs=1e-4)
    assert wilson(14, 20) == pytest.approx((0.4810, 0.8545), abs=1e-4)
    assert wilson(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson(20, 20) == pytest.approx((0.8389, 1.0), abs=1e-4)
    assert wilson(1, 2) == pytest.approx((0.0945, 0.9055), abs=1e-4)
    with pytest.raises(ValueError):
        wilson(3, 2)
    assert fmt_rate(Rate(15, 20)) == "75% [53–89] (20)"
    assert fmt_rate(Rate(2, 3), 1, counts=True) == "2/3 = 66.7% [20.8–93.9]"
    assert fmt_rate(None) == "—"


def test_method_order() -> None:
    assert order_methods(["zeta", "inverse_prompt", "alpha", "no_validator", "self_correction",
                          "external_validator"]) == [
        "no_validator", "external_validator", "self_correction", "inverse_prompt", "alpha", "zeta"]


def test_load_dedupes_and_skips_bad_lines(run_dir: Path) -> None:
    recs = load_records([run_dir, run_dir / "1"])  # nested and repeated directories read once
    assert len(recs) == len(fixture_records())
    keys = {(r.domain, r.n, r.problem_id, r.method, r.model, r.seed) for r in recs}
    assert len(keys) == len(recs)


def test_one_reader_counts_what_it_skips_for_the_report_and_the_viewer(run_dir: Path, caplog) -> None:
    """`read_episode_records` is what `ip-report`, the viewer and the runner read records with: the same
    records, the same counts, warnings naming the file and line, bounded per file."""
    from ip_runtime.report.tables import load_record_set
    from ip_runtime.view import collect

    bad = run_dir / "1" / "episodes.jsonl"
    for k in range(7):  # JSON objects that are not records: more than the per-file warning bound
        append_jsonl(bad, {"domain": "blocksworld", "n": k})
    with caplog.at_level("WARNING", logger="ip_runtime.records.episode"):
        found = load_record_set([run_dir])
    assert len(found) == len(fixture_records()) and (found.invalid, found.duplicates) == (8, 1)
    assert found.files[0] == run_dir / "0" / "episodes.jsonl" and found.files[-1] == bad
    lines = [r.getMessage() for r in caplog.records]
    per_line = [m for m in lines if "not a valid episode record" in m]
    assert len(per_line) == 5 and all(m.startswith(f"{bad}:") for m in per_line)
    assert f"{bad}: 3 more invalid episode record(s) skipped" in lines
    assert "skipped 1 duplicate episode record(s)" in lines
    view = collect([run_dir])
    assert [e.record for e in view.episodes] == found.records
    assert (view.invalid, view.duplicates) == (found.invalid, found.duplicates)
    assert len(list(read_records(bad))) == len(fixture_records()) - len(fixture_records()) // 2 + 1  # the duplicate too


def test_figures_equal_hand_computed(run_dir: Path) -> None:
    rep = build_report(load_records([run_dir]))
    assert rep.models == ["m1", "m2"]
    assert rep.methods_of("m1") == ["no_validator", "self_correction", "inverse_prompt", "ip_ablation"]
    succ = {(c.model, c.scenario, c.method): c.success for c in rep.success}
    assert succ[("m1", ("blocksworld", 3), "inverse_prompt")] == Rate(15, 20)
    assert succ[("m1", ("blocksworld", 3), "no_validator")] == Rate(10, 20)
    assert succ[("m1", ("ballmoving", 4), "inverse_prompt")] == Rate(0, 10)
    assert succ[("m1", None, "inverse_prompt")] == Rate(15, 30)  # pooled average
    assert succ[("m1", None, "no_validator")] == Rate(15, 30)
    assert succ[("m2", None, "inverse_prompt")] == Rate(1, 1)

    acc = {(c.model, c.scenario, c.method): c for c in rep.accuracy}
    bw = acc[("m1", ("blocksworld", 3), "inverse_prompt")]
    assert (bw.tp, bw.tn, bw.fp, bw.fn, bw.m) == (12, 2, 3, 3, 20)
    assert bw.accuracy == Rate(14, 20)  # (12 + 2) / 20 = 70 %, Wilson [48.1, 85.5]
    assert acc[("m1", ("ballmoving", 4), "inverse_prompt")].accuracy == Rate(10, 10)
    assert acc[("m1", None, "inverse_prompt")].accuracy == Rate(24, 30)
    assert acc[("m1", ("blocksworld", 3), "no_validator")].accuracy is None

    conf = {(s.model, s.method, s.domain): s for s in rep.steps}
    sc = conf[("m1", "self_correction", "blocksworld")]
    assert (sc.true_accept, sc.false_accept, sc.true_reject, sc.false_reject) == (1, 3, 2, 1)
    assert sc.false_accept_rate == Rate(3, 5)  # 5 truly infeasible steps, 3 accepted
    assert sc.false_reject_rate == Rate(1, 2)  # 2 truly feasible steps, 1 rejected
    assert sc.accuracy == Rate(3, 7)
    # 3 steps with an inapplicable or ungroundable action, 2 of them accepted
    assert (sc.inapplicable, sc.accepted_inapplicable) == (3, 2) and sc.inapplicable_accept_rate == Rate(2, 3)
    assert conf[("m1", "self_correction", None)].steps == 7
    assert conf[("m1", "no_validator", None)].steps == 0

    cost = {(c.model, c.method): c for c in rep.cost}
    ip = cost[("m1", "inverse_prompt")]
    assert (ip.episodes, ip.solved, ip.errors) == (30, 15, 1)
    assert ip.lm_calls == 20 * 10 + 10 * 30
    assert ip.calls_per_solved == pytest.approx(500 / 15)
    assert ip.tokens_per_solved == pytest.approx((20 * 120 + 10 * 360) / 15)
    assert ip.mean_wall_s == pytest.approx((20 * 0.5 + 10 * 1.0) / 30)
    assert cost[("m1", "ip_ablation")].calls_per_solved == 0.0
    assert CostRow("m", "x", 3, 0, 0, 9, 0, 0, 0.0, 3).calls_per_solved is None  # nothing solved

    att = {(a.model, a.scenario, a.method): a for a in rep.attempts}
    a = att[("m1", ("blocksworld", 3), "inverse_prompt")]
    # attempts 1 + i % 3 over i = 0..19: seven 1s, seven 2s, six 3s
    assert a.mean == pytest.approx((7 * 1 + 7 * 2 + 6 * 3) / 20)
    assert att[("m1", ("ballmoving", 4), "inverse_prompt")].mean == 11


def test_markdown_cells(run_dir: Path) -> None:
    md = render_markdown(build_report(load_records([run_dir])))
    assert "| blocksworld N=3 † | 50% [30–70] (20) | 0% [0–79] (1) | 75% [53–89] (20) | — |" in md  # †: 50 vs 75 % needs 58 a cell
    assert "| Average † | 50% [33–67] (30) |" in md
    assert "| blocksworld N=3 | — | 0% [0–79] (1) | 70% [48–85] (20) | — |" in md  # Table II
    assert "3/5 = 60.0% [23.1–88.2]" in md  # false accepts of self_correction
    assert "## Table I: success rate — m2" in md


def test_cli_writes_tables_and_png(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rep"
    assert report_cli([str(run_dir), "--out", str(out)]) == 0
    assert "Table I" in capsys.readouterr().out
    for name in ("report.md", "table1.csv", "table2.csv", "steps.csv", "cost.csv", "attempts.csv"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "attempts.png").read_bytes()[:8] == PNG_MAGIC
    rows = list(csv.DictReader((out / "table1.csv").open()))
    row = next(r for r in rows if r["model"] == "m1" and r["scenario"] == "blocksworld N=3"
               and r["method"] == "inverse_prompt")
    assert (row["successes"], row["M"]) == ("15", "20")
    assert float(row["ci_low"]) == pytest.approx(0.5313, abs=1e-4)
    assert float(row["ci_high"]) == pytest.approx(0.8881, abs=1e-4)


def test_cli_default_out_is_the_run_dir(run_dir: Path) -> None:
    assert report_cli([str(run_dir), "-q"]) == 0
    assert (run_dir / "attempts.png").exists() and (run_dir / "report.md").exists()


@pytest.mark.parametrize("make", ["missing", "empty", "invalid_only"])
def test_cli_bad_run_dir_is_one_line_exit_2(make: str, tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    d = tmp_path / "d"
    if make != "missing":
        d.mkdir()
    if make == "invalid_only":
        (d / "episodes.jsonl").write_text(json.dumps({"domain": "x"}) + "\n")
    assert report_cli([str(d)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ip-report: error:"), err


def test_load_records_needs_a_dir() -> None:
    with pytest.raises(InputError):
        load_records([])
