"""`ip_runtime.records.episode`: the episode record file. Records are written whole or not at all (a short write on a
full disk is undone and reported in one line, a Ctrl-C during fsync keeps the whole line), lines that are not valid
UTF-8 are skipped with a warning naming file and line, and a record without execution still reads. Fuzzed
episodes.jsonl: the JSONL and record readers (and the report's loader) skip junk, and appending after junk leaves a
readable record. The one reader behind the report and the viewer gives both the same records and counts of invalid and
duplicate lines, its warnings bounded per file; across run directories a record that ran beats one that ended in an
infrastructure error."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest
from support.episode_records import run_dir  # noqa: F401, F811  (a fixture)
from support.execution_runs import symbolic_run  # noqa: F401, F811  (a fixture)
from support.netutil import NO_LOOPBACK, loopback_ok

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from hypothesis import given
from support.execution_runs import _record
from support.records import _rec

from ip_runtime.core.errors import InputError
from ip_runtime.records.episode import (  # noqa: E402
    INFRASTRUCTURE,
    append_jsonl,
    read_jsonl,
    read_records,
)
from ip_runtime.report.tables import load_record_set  # noqa: E402

# hypothesis's profiles (ci, long: $IP_FUZZ_PROFILE) are registered and loaded by support.fuzzing
from support.disk_faults import _FullDiskOS
from support.episode_records import fixture_records
from support.fuzzing import _file, _one_line, _record_lines, inputs
from support.records import record

from ip_runtime.core.errors import OutputError


@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
def test_across_run_directories_a_record_that_ran_beats_one_that_did_not(tmp_path: Path) -> None:
    for name, rec in (("a", _rec("p01", error=f"{INFRASTRUCTURE}LMServerError: 500")), ("b", _rec("p01", True))):
        (tmp_path / name).mkdir()
        append_jsonl(tmp_path / name / "episodes.jsonl", rec)
    found = load_record_set([tmp_path])
    assert len(found) == 1 and found.records[0].success and found.duplicates == 1


def test_a_record_without_execution_still_reads(symbolic_run: Path, tmp_path: Path) -> None:
    rec = _record(symbolic_run)
    rec.pop("execution")
    (tmp_path / "episodes.jsonl").write_text(json.dumps(rec) + "\n")
    (old,) = list(read_records(tmp_path / "episodes.jsonl"))
    assert old.execution is None and old.execution_replans == rec["execution_replans"]


@given(inputs("jsonl"))
def test_jsonl_reader(data: bytes) -> None:
    from ip_runtime.report.tables import load_records

    path = _file("episodes.jsonl", data)
    objs = list(read_jsonl(path))
    assert all(isinstance(o, dict) for o in objs)
    records = list(read_records(path))
    assert len(records) <= len(objs)
    try:
        loaded = load_records([path.parent])
    except InputError as exc:
        _one_line(exc)
    else:
        assert 1 <= len(loaded) <= len(records)
    append_jsonl(path, json.loads(_record_lines()[1]))  # appending after any junk leaves a readable record
    assert [r.problem_id for r in read_records(path)][-1] == "p02"


# --------------------------------------------------------------------------- 2. invalid UTF-8 in records
def test_invalid_utf8_line_is_skipped_with_a_warning(tmp_path: Path, caplog) -> None:
    path = tmp_path / "episodes.jsonl"
    append_jsonl(path, record("p01"))
    good = path.read_bytes()
    # a torn multi-byte write: "é" cut after its first byte, then the next record
    path.write_bytes(good + b'{"domain": "caf\xc3\n' + b"\xff\xfe garbage \x80\n")
    append_jsonl(path, record("p02"))
    with caplog.at_level("WARNING"):
        got = [r["problem_id"] for r in read_jsonl(path)]
    assert got == ["p01", "p02"]
    text = caplog.text
    assert f"{path}:2" in text and f"{path}:3" in text and "UTF-8" in text

def test_short_write_is_undone_and_reported(tmp_path: Path, monkeypatch) -> None:
    import ip_runtime.records.episode as records

    path = tmp_path / "episodes.jsonl"
    append_jsonl(path, record("p01"))
    before = path.read_bytes()
    monkeypatch.setattr(records, "os", _FullDiskOS(room=0))
    with pytest.raises(OutputError, match="No space left on device") as exc:
        append_jsonl(path, record("p02"))
    monkeypatch.undo()
    assert "\n" not in str(exc.value) and str(path) in str(exc.value)
    assert path.read_bytes() == before  # the third of a record that reached the disk is gone
    assert [r["problem_id"] for r in read_jsonl(path)] == ["p01"]

def test_ctrl_c_after_a_whole_write_keeps_the_record(tmp_path: Path, monkeypatch) -> None:
    """A Ctrl-C during the fsync: the line is whole and a reader may have seen it, so it stays (an earlier
    version took it back, and test_resume.py's ctrl-c case saw its only record vanish)."""
    import ip_runtime.records.episode as records

    class _InterruptedFsync(_FullDiskOS):
        def fsync(self, fd):
            raise KeyboardInterrupt

    path = tmp_path / "episodes.jsonl"
    monkeypatch.setattr(records, "os", _InterruptedFsync(room=5))
    with pytest.raises(KeyboardInterrupt):
        append_jsonl(path, record("p01"))
    monkeypatch.undo()
    assert [r["problem_id"] for r in read_jsonl(path)] == ["p01"]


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
