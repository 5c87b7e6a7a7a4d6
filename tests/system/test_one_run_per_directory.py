"""One process per run directory: a second ip-run into a busy directory exits 2 naming the directory and the owner's
PID, a kill -9 releases the lock, and a rerun completes each planned episode once. The first run is held at a known
model call by tests/support/run_driver.py, so the test is decided by events, not by timing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

from support.configs import TESTS_DIR

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
from support.commands import ENV, one_line_error, run_args
from support.configs import composed
from support.records import keys
from support.scripted import oracle_factory

from ip_runtime.core.runlock import LOCK_FILE, RunDirBusy, hold_run_dir

TESTS = TESTS_DIR

DRIVER = [sys.executable, str(TESTS / "support" / "run_driver.py")]

@pytest.mark.subprocess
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

@pytest.mark.subprocess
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
    from ip_runtime.run.job import (
        run,  # the rerun in this process: the lock died with the first
    )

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
