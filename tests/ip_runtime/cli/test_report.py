"""`ip_runtime.cli.report`: ip-report's main in-process writes the Markdown report, the CSV tables and the attempts PNG
(into the run directory unless told otherwise), Table I holding the figures of `support.episode_records`' records; an
unwritable output, a binary or directory episodes.jsonl and a missing, empty or invalid run directory end in one line
and exit 2."""

from __future__ import annotations

import json
import os
from pathlib import Path

from support.commands import binary_file  # noqa: F401, F811  (a fixture)
from support.episode_records import run_dir  # noqa: F401, F811  (a fixture)

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import csv

import pytest
from support.commands import _exit2
from support.records import record

from ip_runtime.cli.report import main as report_cli
from ip_runtime.records.episode import append_jsonl


def test_ip_report_bad_paths(tmp_path: Path, binary_file: Path, capsys) -> None:
    from ip_runtime.cli.report import main as ip_report

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    append_jsonl(run_dir / "episodes.jsonl", record("p01"))
    err = _exit2(ip_report, [str(run_dir), "-q", "--out", str(binary_file)], capsys, "ip-report")
    assert str(binary_file) in err
    _exit2(ip_report, [str(run_dir), "-q", "--out", "/proc/ip-report-test"], capsys, "ip-report")
    _exit2(ip_report, [str(run_dir), "-q", "--out", str(binary_file / "sub")], capsys, "ip-report")

    binary_run = tmp_path / "binary_run"
    binary_run.mkdir()
    (binary_run / "episodes.jsonl").write_bytes(bytes(range(256)) * 8)
    err = _exit2(ip_report, [str(binary_run), "-q"], capsys, "ip-report")
    assert "no episode records" in err

    dir_run = tmp_path / "dir_run"
    (dir_run / "episodes.jsonl").mkdir(parents=True)
    err = _exit2(ip_report, [str(dir_run), "-q"], capsys, "ip-report")
    assert "directory" in err


PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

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
