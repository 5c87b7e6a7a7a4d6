"""Issue 10: concurrent runs, full disks, unreadable records and runaway inputs lose nothing and crash nothing.

One test (or a few) per defect; each failed on main before the fix. Subprocess tests drive the real
``ip-run`` entry point through tests/run_driver.py (a scripted model instead of a served one).
"""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import pytest

from ip_runtime.domains import load_domain
from ip_runtime.core.errors import MAX_MESSAGE, InputError, OutputError, bound_message, clip, quote
from ip_runtime.planning.generators import generate
from ip_runtime.records.episode import INFRASTRUCTURE, EpisodeRecord, append_jsonl, read_jsonl, read_records
from ip_runtime.core.runlock import LOCK_FILE, RunDirBusy, hold_run_dir
from support.configs import composed
from support.scripted import oracle_factory, oracle_for, refuse, scripted_lm

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
DRIVER = [sys.executable, str(TESTS / "run_driver.py")]
ENV = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True", "PYTHONPATH": f"{REPO}{os.pathsep}{TESTS}"}


def run_args(run_dir: Path, count: int = 2, method: str = "no_validator") -> list[str]:
    return [f"method={method}", f"count={count}", "translate=false", "cache=false", "progress=false",
            f"hydra.run.dir={run_dir}"]


def keys(path: Path) -> list[str]:
    return [r["key"] for r in read_jsonl(path)]


def record(problem_id: str = "p01", **kw) -> EpisodeRecord:
    base = dict(domain="blocksworld", n=3, problem_id=problem_id, seed=0, method="no_validator", model="m",
                success=True, validator_accepted=None, attempts=1, plan=["(pickup b1)"], key=f"k/{problem_id}")
    return EpisodeRecord(**{**base, **kw})


def one_line_error(stderr: str, prog: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith(f"{prog}: error: ")]
    assert errors, stderr[-2000:]
    assert "Traceback" not in stderr, stderr[-3000:]
    return errors[-1]


# ----------------------------------------------------------------------------------- 1. one run per dir
def test_lock_refuses_a_second_holder_and_names_the_owner(tmp_path: Path) -> None:
    with hold_run_dir(tmp_path / "run") as d:
        assert (d / LOCK_FILE).read_text().strip() == str(os.getpid())
        with pytest.raises(RunDirBusy) as exc:
            with hold_run_dir(tmp_path / "run"):
                pass
        assert str(tmp_path / "run") in str(exc.value) and f"process {os.getpid()}" in str(exc.value)
        assert "\n" not in str(exc.value)
    assert not (tmp_path / "run" / LOCK_FILE).exists()  # a finished run leaves its directory as it was
    with hold_run_dir(tmp_path / "run"):  # released when the block ends
        pass


def test_kill_9_releases_the_lock(tmp_path: Path) -> None:
    code = ("import sys; from ip_runtime.core.runlock import hold_run_dir\n"
            "with hold_run_dir(sys.argv[1]):\n    print('held', flush=True); sys.stdin.read()")  # until killed
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=ENV)
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(RunDirBusy, match=f"process {proc.pid}"):
            with hold_run_dir(tmp_path):
                pass
    finally:
        proc.kill()
        proc.wait()
    with hold_run_dir(tmp_path):
        pass


def test_two_ip_runs_into_one_directory(tmp_path: Path) -> None:
    """The second exits 2 naming the directory and the first's PID; after a kill -9 of the first, a rerun
    completes the planned episodes, each once (main: both ran every episode, 6 records for 3).

    Decided by events: the first run holds at the first model call of its second episode (run_driver's
    DRIVER_HOLD_PROBLEM) until it is killed, so it is certainly running, with one record written, while
    the second starts, however slow the machine."""
    run_dir = tmp_path / "run"
    episodes = run_dir / "episodes.jsonl"
    held = tmp_path / "held"
    first = subprocess.Popen([*DRIVER, *run_args(run_dir, count=3)], cwd=tmp_path, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True,
                             env={**ENV, "DRIVER_HOLD_PROBLEM": "p02", "DRIVER_HELD": str(held)})
    try:
        wait_for_marker(held, first)
        assert (run_dir / LOCK_FILE).read_text().strip() == str(first.pid)
        second = subprocess.run([*DRIVER, *run_args(run_dir, count=3)], cwd=tmp_path, capture_output=True,
                                text=True, env=ENV, timeout=300)
        assert first.poll() is None, "the first run ended while held"
        assert second.returncode == 2, second.stderr[-2000:]
        line = one_line_error(second.stderr, "ip-run")
        assert str(run_dir) in line and f"process {first.pid}" in line and "workers=" in line
    finally:
        first.kill()
        first.wait()
    before = keys(episodes)
    assert len(before) == 1 and before[0].split("/")[2] == "p01", before  # the second did not write either
    from ip_runtime.run.job import run  # the rerun in this process: the lock died with the first

    summary = run(composed(run_args(run_dir, count=3)[:-1] + [f"run_dir={run_dir}"]),
                  lm_factory=oracle_factory("blocksworld", count=3))
    assert summary.done == 3 - len(before) == 2
    after = keys(episodes)
    assert len(after) == 3 and len(set(after)) == 3 and after[0] == before[0]
    assert json.loads((run_dir / "summary.json").read_text())["rows"][0]["episodes"] == 3


def wait_for_marker(marker: Path, proc: subprocess.Popen, limit_s: float = 300) -> str:
    """Wait until `proc` creates `marker` (it holds there); fail with its stderr if it ends first.
    The limit only bounds a broken run: the wait ends at the event, however long it takes."""
    deadline = time.monotonic() + limit_s
    while not marker.exists():
        if proc.poll() is not None:
            err = proc.stderr.read() if proc.stderr else ""
            raise AssertionError(f"the run ended (exit {proc.returncode}) before it reached its hold: {err[-3000:]}")
        assert time.monotonic() < deadline, f"the run did not reach its hold within {limit_s:.0f} s"
        time.sleep(0.02)
    return marker.read_text().strip()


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


def test_report_and_resume_read_past_invalid_utf8(tmp_path: Path, capsys) -> None:
    from ip_runtime.cli.report import main as report
    from ip_runtime.run.job import run

    run_dir = tmp_path / "run"
    cfg = composed(["method=no_validator", "count=2", "translate=false", "cache=false", "progress=false",
                    f"run_dir={run_dir}"])
    first = run(composed(["method=no_validator", "count=1", "translate=false", "cache=false", "progress=false",
                          f"run_dir={run_dir}"]), lm_factory=oracle_factory("blocksworld", count=2))
    assert first.done == 1
    with (run_dir / "episodes.jsonl").open("ab") as fh:
        fh.write(b"\xc3(\xa0\xa1 not utf-8\n")
    assert report([str(run_dir), "-q"]) == 0
    summary = run(cfg, lm_factory=oracle_factory("blocksworld", count=2))
    assert (summary.done, summary.skipped) == (1, 1)
    assert sorted(keys(run_dir / "episodes.jsonl")) == sorted(set(keys(run_dir / "episodes.jsonl")))
    assert len(keys(run_dir / "episodes.jsonl")) == 2


def test_a_json_line_that_is_no_record_does_not_stop_a_resume(tmp_path: Path) -> None:
    from ip_runtime.run.job import run

    run_dir = tmp_path / "run"
    run_dir.mkdir()
    (run_dir / "episodes.jsonl").write_text('7\n{"not": "a record"}\n[1, 2]\n')
    summary = run(composed(["method=no_validator", "count=1", "translate=false", "cache=false", "progress=false",
                            f"run_dir={run_dir}"]), lm_factory=oracle_factory("blocksworld", count=1))
    assert summary.done == 1 and summary.rows[0].episodes == 1
    assert len(list(read_records(run_dir / "episodes.jsonl"))) == 1


def test_transcript_reader_skips_an_invalid_utf8_line(tmp_path: Path) -> None:
    from ip_runtime.lm import read_transcript

    path = tmp_path / "transcripts.jsonl"
    path.write_bytes(b'{"a": 1}\n{"b": "\xe2\x82"}\n{"c": 3}\n')
    assert read_transcript(path) == [{"a": 1}, {"c": 3}]


# ---------------------------------------------------------------------------------------- 3. full disk
class _FullDiskOS:
    """`os` for ip_runtime.records.episode, whose `write` reaches the disk `room` more times, short-writes once,
    then fails with ENOSPC (only the record writer sees it: nothing else in the process is touched)."""

    def __init__(self, room: int) -> None:
        self.room = room

    def __getattr__(self, name):
        return getattr(os, name)

    def write(self, fd, data):
        self.room -= 1
        if self.room >= 0:
            return os.write(fd, data)
        if self.room == -1:
            return os.write(fd, bytes(data)[: len(data) // 3])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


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


def _oracle_build(count: int):
    factory = oracle_factory("blocksworld", count=count)
    return lambda cfg, transcript=None, **kw: factory(transcript)


def test_full_disk_during_a_run_then_rerun(tmp_path: Path, monkeypatch, capsys) -> None:
    """ENOSPC on the third record: one line, exit 2, two whole records and nothing torn; a rerun after
    space is freed completes exactly the planned episodes (main: a traceback, and a short write went
    undetected and was counted as done)."""
    import ip_runtime.records.episode as records
    import ip_runtime.lm.session as session
    from ip_runtime.cli.run import _job

    run_dir = tmp_path / "run"
    episodes = run_dir / "episodes.jsonl"
    cfg = composed(run_args(run_dir, count=4)[:-1] + [f"run_dir={run_dir}"])
    monkeypatch.setattr(session, "build_lm", _oracle_build(4))
    monkeypatch.setattr(records, "os", _FullDiskOS(room=2))
    with pytest.raises(SystemExit) as exc:
        _job(cfg)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("ip-run: error: ") and len(err.strip().splitlines()) == 1, err
    assert "No space left on device" in err and str(episodes) in err
    assert episodes.read_bytes().endswith(b"\n")
    assert len(episodes.read_bytes().splitlines()) == len(keys(episodes)) == 2
    assert not list(run_dir.rglob("*.tmp"))
    monkeypatch.setattr(records, "os", os)
    _job(cfg)
    assert "2 episode(s) run, 2 already done" in capsys.readouterr().out
    after = keys(episodes)
    assert len(after) == 4 and len(set(after)) == 4


def _small_tmpfs(where: Path, size: str) -> bool:
    where.mkdir()
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                              capture_output=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="mounting a tmpfs needs root")
@pytest.mark.parametrize("size", ["64k", "120k", "200k"])  # full in problems/, in transcripts, in records
def test_a_really_full_disk(size: str, tmp_path: Path, monkeypatch, capsys) -> None:
    """ip-run and ip-generate on a small tmpfs: one line and exit 2, no temporary file left; after the
    mount grows, the same commands complete exactly the planned episodes and problems (main: exit 1 with
    1 to 38 tracebacks, pNN.pddl.tmp left behind, a torn record)."""
    import ip_runtime.lm.session as session
    from ip_runtime.cli.generate import main as ip_generate
    from ip_runtime.cli.run import _job

    mnt = tmp_path / "small"
    if not _small_tmpfs(mnt, size):
        pytest.skip("cannot mount a tmpfs here (the injected-error tests above cover the code path)")
    try:
        run_dir = mnt / "run"
        cfg = composed(run_args(run_dir, count=8)[:-1] + [f"run_dir={run_dir}"])
        monkeypatch.setattr(session, "build_lm", _oracle_build(8))
        with pytest.raises(SystemExit) as exc:
            _job(cfg)
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert err.startswith("ip-run: error: ") and len(err.strip().splitlines()) == 1, err
        assert "No space left on device" in err
        assert not list(mnt.rglob("*.tmp"))
        assert ip_generate(["count=40", f"out={mnt / 'set'}"]) == 2
        err = capsys.readouterr().err
        assert "No space left on device" in err and len(err.strip().splitlines()) == 1, err
        assert not list(mnt.rglob("*.tmp"))

        subprocess.run(["mount", "-o", "remount,size=8m", str(mnt)], check=True, capture_output=True, timeout=10)
        _job(cfg)
        after = keys(run_dir / "episodes.jsonl")
        assert len(after) == 8 and len(set(after)) == 8
        assert ip_generate(["count=40", f"out={mnt / 'set'}"]) == 0
        assert len(list((mnt / "set").glob("p*.plan"))) == 40
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True, timeout=10)


# --------------------------------------------------------------------------- 4. paths: exit 2, one line
@pytest.fixture()
def binary_file(tmp_path: Path) -> Path:
    p = tmp_path / "binary"
    p.write_bytes(bytes(range(256)) * 4)
    return p


def _exit2(main, argv: list[str], capsys, prog: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{prog}: error: ") and len(err.strip().splitlines()) == 1, err
    return err


def test_ip_generate_bad_paths(tmp_path: Path, binary_file: Path, capsys) -> None:
    from ip_runtime.cli.generate import main as ip_generate

    err = _exit2(ip_generate, ["count=1", f"out={binary_file}"], capsys, "ip-generate")
    assert str(binary_file) in err
    _exit2(ip_generate, ["count=1", "out=/proc/ip-generate-test"], capsys, "ip-generate")
    err = _exit2(ip_generate, [f"domain={binary_file}", "count=1", f"out={tmp_path / 'o'}"], capsys, "ip-generate")
    assert str(binary_file) in err
    err = _exit2(ip_generate, ["count=1", "out="], capsys, "ip-generate")
    assert "out:" in err
    assert not Path("outputs").exists() or not any(Path("outputs/problems").glob("blocksworld-n3-s0*"))


def test_ip_validate_binary_domain_yaml(tmp_path: Path, capsys) -> None:
    from ip_runtime.cli.validate import main as ip_validate

    folder = tmp_path / "dom"
    folder.mkdir()
    (folder / "domain.yaml").write_bytes(b"name: \xff\xfe\x00\x81binary")
    plan = tmp_path / "p.plan"
    plan.write_text("")
    for arg in (folder, folder / "domain.yaml"):
        err = _exit2(ip_validate, [str(arg), str(plan), str(plan)], capsys, "ip-validate")
        assert "domain.yaml" in err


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


# ------------------------------------------------------------------------------- 5. runaway generation
def test_ip_generate_refuses_a_runaway_size_up_front(tmp_path: Path, capsys) -> None:
    """main: n=60 ran with no output until killed (here: until the timeout)."""
    from ip_runtime.cli.generate import main as ip_generate

    done = subprocess.run([sys.executable, "-m", "ip_runtime.cli.generate", "n=60", f"out={tmp_path / 'a'}"],
                          capture_output=True, text=True, env=ENV, timeout=600)
    assert done.returncode == 2, done.stderr[-2000:]
    line = one_line_error(done.stderr, "ip-generate")
    assert "n: 60 is above blocksworld's limit of 7" in line and "max_n" in line
    t0 = time.process_time()
    err = _exit2(ip_generate, ["n=1000000", f"out={tmp_path / 'b'}"], capsys, "ip-generate")
    assert "1000000" in err and time.process_time() - t0 < 1
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.parametrize("name", ["blocksworld", "ballmoving", "cooking", "gripper"])
def test_every_domain_documents_a_bound(name: str) -> None:
    domain = load_domain(name)
    limit = domain.spec.generator.max_n
    assert limit is not None and limit >= 4  # the paper's sizes are 3 and 4
    with pytest.raises(InputError, match="max_n"):
        generate(domain, limit + 1, 1, 0)


def test_generation_reports_progress(capsys) -> None:
    from ip_runtime.cli.generate import _Progress

    calls = []
    generate(load_domain("blocksworld"), 3, 3, 0, progress=lambda *a: calls.append(a))
    assert [c[:2] for c in calls] == [(1, 3), (2, 3), (3, 3)]
    show = _Progress("blocksworld", 7, after_s=2.0, every_s=5.0)
    for done, elapsed in ((1, 0.5), (2, 1.5), (3, 2.5), (4, 4.0), (5, 8.0), (6, 9.0)):
        show(done, 6, elapsed)
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["ip-generate: blocksworld n=7: 3/6 problems with reference plans, 2 s",
                     "ip-generate: blocksworld n=7: 5/6 problems with reference plans, 8 s",
                     "ip-generate: blocksworld n=7: 6/6 problems with reference plans, 9 s"]


# ------------------------------------------------------------------------------ 6. bounded error text
def test_a_megabytes_long_action_name_gives_a_short_error() -> None:
    """main: a 50 MB name gave a 100 MB one-line error (5 MB here, to keep the test quick)."""
    from ip_runtime.sim.plans import parse_plan

    domain = load_domain("blocksworld")
    task = generate(domain, 3, 1, 0)[0].task(domain)
    name = "x" * 5_000_000
    with pytest.raises(InputError) as exc:
        parse_plan(task, f"(pickup b1)\n({name} b1)\n", source="big.plan")
    msg = str(exc.value)
    assert len(msg) <= MAX_MESSAGE and msg.startswith("big.plan:2: ") and "…(" in msg and "chars)" in msg
    assert "(5000002 chars)" in msg  # the quoted "(xxx…" with its parentheses


def test_message_helpers() -> None:
    assert clip("abc") == "abc" and clip("a" * 300) == "a" * 200 + "…(300 chars)"
    assert quote("ab") == "'ab'" and quote("b" * 201) == repr("b" * 200) + "…(201 chars)"
    once = bound_message("x " + "y" * 10_000 + " z\nsecond line")
    assert once == bound_message(once)  # idempotent: a re-raised message keeps its figures
    assert "\n" not in once and "…(10000 chars)" in once
    assert len(bound_message("word " * 100_000)) <= MAX_MESSAGE + 40


# ------------------------------------------------------------------ 7. exit code: infrastructure only
def test_ip_run_exits_3_when_every_episode_hit_infrastructure(tmp_path: Path, monkeypatch, capsys) -> None:
    import ip_runtime.lm.session as session
    from ip_runtime.cli.run import EXIT_INFRASTRUCTURE, _job

    monkeypatch.setattr(session, "build_lm", lambda cfg, transcript=None, **kw: scripted_lm(refuse, transcript, name="down")[0])
    cfg = composed(["method=no_validator", "count=2", "translate=false", "cache=false", "progress=false",
                    f"run_dir={tmp_path / 'down'}"])
    with pytest.raises(SystemExit) as exc:
        _job(cfg)
    assert exc.value.code == EXIT_INFRASTRUCTURE == 3
    assert "all 2 episode(s) ended in an infrastructure error" in capsys.readouterr().err
    errors = [r.error for r in read_records(tmp_path / "down" / "episodes.jsonl")]
    assert len(errors) == 2 and all(e.startswith(INFRASTRUCTURE) and "connection refused" in e for e in errors)


def test_ip_run_exits_0_when_the_model_only_planned_badly(tmp_path: Path, monkeypatch) -> None:
    import ip_runtime.lm.session as session
    from ip_runtime.cli.run import _job

    bad = lambda step, x: {"action": "(done)", "next_state": []}  # noqa: E731: parses, plans nothing
    monkeypatch.setattr(session, "build_lm", lambda cfg, transcript=None, **kw: scripted_lm(bad, transcript)[0])
    _job(composed(["method=no_validator", "count=2", "translate=false", "cache=false", "progress=false",
                   f"run_dir={tmp_path / 'bad'}"]))
    recs = list(read_records(tmp_path / "bad" / "episodes.jsonl"))
    assert len(recs) == 2 and not any(r.success for r in recs)
    assert not any((r.error or "").startswith(INFRASTRUCTURE) for r in recs)


def test_an_atomic_write_that_fails_leaves_the_old_file_and_no_temporary(tmp_path: Path, monkeypatch) -> None:
    """summary.json, problem files: a write that fails half-way (here: the disk fills at fsync) raises,
    keeps the old content and removes its temporary file (main left `.summary.json.PID.tmp` behind)."""
    import errno

    import ip_runtime.core.atomic as atomic

    target = tmp_path / "summary.json"
    target.write_text("old\n", encoding="utf-8")

    def full(_fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", full)
    with pytest.raises(OSError, match="No space"):
        atomic.write_text_atomic(target, "new\n" * 1000)
    assert target.read_text(encoding="utf-8") == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]
    monkeypatch.undo()
    atomic.write_text_atomic(target, "new\n")
    assert target.read_text(encoding="utf-8") == "new\n" and len(list(tmp_path.iterdir())) == 1


def test_a_sweep_exits_3_for_jobs_that_ran_in_other_processes(tmp_path: Path, monkeypatch) -> None:
    """The joblib launcher runs jobs in worker processes: the sweep's own process reads their summaries
    when the sweep ends (main: `ip-run -m hydra/launcher=joblib ...` with a server that is down exited 0)."""
    import time

    from omegaconf import OmegaConf

    import ip_runtime.cli.run as cli_run

    monkeypatch.setattr(cli_run, "_broken_jobs", [])
    sweep = tmp_path / "sweep"
    old = sweep / "9"
    old.mkdir(parents=True)
    (old / "summary.json").write_text(json.dumps({"done": 1, "infrastructure_errors": 1, "run_dir": str(old)}))
    os.utime(old / "summary.json", (time.time() - 3600, time.time() - 3600))  # an earlier sweep's job
    callback = cli_run.SweepOutcome()
    config = OmegaConf.create({"hydra": {"sweep": {"dir": str(sweep)}}})
    callback.on_multirun_start(config)
    for job, (done, infra) in enumerate([(2, 2), (2, 1), (0, 0)]):
        (sweep / str(job)).mkdir()
        (sweep / str(job) / "summary.json").write_text(
            json.dumps({"done": done, "infrastructure_errors": infra, "run_dir": str(sweep / str(job))}))
    (sweep / "3").mkdir()
    (sweep / "3" / "summary.json").write_text("{torn")
    callback.on_multirun_end(config)
    assert cli_run._broken_jobs == [str(sweep / "0")]


def test_the_sweep_callback_is_configured(composed) -> None:
    full = composed(hydra=True)
    assert full.hydra.callbacks.sweep_outcome._target_ == "ip_runtime.cli.run.SweepOutcome"


def _main_thread_joins_a_thread() -> bool:
    """Whether the main thread is blocked in `Thread.join` (the runner waiting for its workers)."""
    frame = sys._current_frames().get(threading.main_thread().ident)
    while frame is not None:
        if frame.f_code is threading.Thread.join.__code__:
            return True
        frame = frame.f_back
    return False


def test_ctrl_c_with_workers_cancels_the_queued_episodes(tmp_path: Path) -> None:
    """workers=2, 10 episodes, Ctrl-C after the first record while two episodes run: the running episodes
    finish their records, the queued ones are not started (main ran the whole queue before it stopped),
    and a rerun completes exactly the rest.

    Decided by events, not by timing: the first episode's calls are answered at once; every call of any
    other episode waits on a gate. Once two episodes wait (so the first one's record is written and the
    queue holds the other 7), a real SIGINT goes to the main thread; the gate opens only when the main
    thread waits for its workers to finish, i.e. after it had its chance to cancel the queue."""
    import signal

    from ip_runtime.lm import current_tags
    from ip_runtime.run.job import run

    domain = load_domain("blocksworld")
    oracle = oracle_for(domain, generate(domain, 3, 10, 0))
    cond = threading.Condition()
    gate = threading.Event()
    started: list[str] = []  # episode keys, in the order of their first model calls
    waiting: set[str] = set()

    def gated(step, inputs):
        episode = current_tags()["episode"]  # the runner tags every call of an episode with its key
        with cond:
            if episode not in started:
                started.append(episode)
            if episode != started[0]:
                waiting.add(episode)
                cond.notify_all()
        if episode != started[0] and not gate.wait(300):
            raise RuntimeError("the gate never opened")
        return oracle(step, inputs)

    run_dir = tmp_path / "run"
    path = run_dir / "episodes.jsonl"
    cfg = composed(["method=no_validator", "count=10", "translate=false", "cache=false", "progress=false",
                    "workers=2", f"run_dir={run_dir}"])
    failures: list[str] = []
    at_interrupt: list[list[str]] = []

    def interrupt_then_open_the_gate() -> None:
        try:
            with cond:
                if not cond.wait_for(lambda: len(waiting) == 2, timeout=300):
                    failures.append(f"two episodes never waited at the gate: {started}")
                    return
            at_interrupt.append(keys(path))
            signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)  # Ctrl-C
            deadline = time.monotonic() + 300
            while not _main_thread_joins_a_thread():
                if time.monotonic() > deadline:
                    failures.append("after the SIGINT the main thread never waited for its workers")
                    return
                time.sleep(0.01)
        finally:
            gate.set()

    # Python's own Ctrl-C handler for the test: a suite started in the background by a shell without job
    # control inherits SIGINT ignored, and then no Ctrl-C reaches the run (the earlier version's
    # `_thread.interrupt_main()` silently did nothing: "DID NOT RAISE KeyboardInterrupt", issue 18)
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    interrupter = threading.Thread(target=interrupt_then_open_the_gate, daemon=True)
    try:
        interrupter.start()
        with pytest.raises(KeyboardInterrupt):
            run(cfg, lm_factory=lambda writer: scripted_lm(gated, writer)[0])
        interrupter.join(60)
    finally:
        gate.set()
        signal.signal(signal.SIGINT, previous)
    assert not failures, failures
    assert len(at_interrupt) == 1 and len(at_interrupt[0]) == 1, at_interrupt  # the first episode's record
    first = keys(path)
    # the first and the two running ones, each once; no queued episode had a single model call
    assert len(started) == 3 and sorted(first) == sorted(started), (started, first)
    summary = run(cfg, lm_factory=lambda writer: scripted_lm(oracle, writer)[0])
    after = keys(path)
    assert summary.done == 10 - len(first) == 7 and len(after) == len(set(after)) == 10
