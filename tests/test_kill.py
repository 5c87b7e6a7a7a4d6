"""Kill ``ip-run`` again and again at random points of its work (SIGKILL and SIGINT, half of them in the
middle of a record write) and rerun it into the same directory: after every kill the records are a subset
of the planned episodes with none twice, nothing written before is lost or rewritten, a kill -9 in the
middle of a write leaves a torn line that readers skip, a Ctrl-C there takes the half-written record back
and exits 130 without a traceback, and the final rerun leaves exactly the planned episodes, each once.

The model is the scripted oracle of tests/support/scripted.py behind the real entry point (tests/run_driver.py).
The points are drawn at random (seeded: ``IP_KILL_SEED``) from the run's own events, not from the clock:
the process holds at its k-th model call, or in the middle of its j-th record write (half of the line on
disk), until the test kills it. So every kill lands where it was aimed, on a quiet or a busy machine.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

from ip_runtime.records.episode import read_jsonl
from procutil import default_sigint

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
PLANNED = 6
SEED = int(os.environ.get("IP_KILL_SEED", "10"))
ROUNDS = int(os.environ.get("IP_KILL_ROUNDS", "4"))


def _argv(run_dir: Path) -> list[str]:
    return [sys.executable, str(TESTS / "run_driver.py"), "method=inverse_prompt", f"count={PLANNED}",
            "translate=false", "cache=false", "progress=false", f"hydra.run.dir={run_dir}"]


def _problem_ids(episodes: Path) -> list[str]:
    return [r["problem_id"] for r in read_jsonl(episodes)] if episodes.exists() else []


def _problem_ids_of(data: bytes) -> list[str]:
    """The problem ids of the whole records in `data` (a torn last line skipped, as readers do)."""
    out = []
    for line in data.split(b"\n"):
        try:
            out.append(json.loads(line)["problem_id"])
        except (ValueError, KeyError, TypeError):
            pass
    return out


def _wait_for_hold(marker: Path, proc: subprocess.Popen, limit_s: float = 300) -> bool:
    """Wait until the run holds (it created `marker`); False if it ended first (nothing left to do)."""
    deadline = time.monotonic() + limit_s  # bounds a broken run only: the wait ends at the event
    while not marker.exists():
        if proc.poll() is not None:
            return False
        assert time.monotonic() < deadline, f"the run neither held nor ended within {limit_s:.0f} s"
        time.sleep(0.02)
    return True


def test_random_kills_lose_and_duplicate_nothing(tmp_path: Path) -> None:
    rng = random.Random(SEED)
    run_dir = tmp_path / "run"
    episodes = run_dir / "episodes.jsonl"
    held = tmp_path / "held"
    base_env = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True", "PYTHONPATH": f"{REPO}{os.pathsep}{TESTS}",
                "DRIVER_HELD": str(held)}
    # alternate the signal; rounds 0 and 3 (of every 4) hold in the middle of the 1st or 2nd record write,
    # the others at one of the first 45 model calls (an episode makes 21 to 41): each round adds at most
    # one whole record, so the default 4 rounds all find work to kill
    plan = [(signal.SIGKILL if i % 2 == 0 else signal.SIGINT, i % 4 in (0, 3)) for i in range(ROUNDS)]
    torn = clean_interrupts = 0
    seen: list[str] = []
    for sig, mid_write in plan:
        held.unlink(missing_ok=True)
        before = episodes.read_bytes() if episodes.exists() else b""
        hold = ({"DRIVER_HOLD_WRITE": str(rng.choice([1, 2]))} if mid_write
                else {"DRIVER_HOLD_CALL": str(rng.randint(1, 45))})
        proc = subprocess.Popen(_argv(run_dir), cwd=tmp_path, env={**base_env, **hold}, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                preexec_fn=default_sigint)
        try:
            landed = _wait_for_hold(held, proc)
            if landed:
                os.killpg(proc.pid, sig)
            _, err = proc.communicate(timeout=300)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        ids = _problem_ids(episodes)
        assert not [k for k, c in Counter(ids).items() if c > 1], ids
        assert set(ids) <= {f"p{i:02d}" for i in range(1, PLANNED + 1)}
        assert ids[: len(seen)] == seen  # nothing written before is lost or rewritten
        seen = ids
        if not landed:  # the run finished before its hold point: every planned episode is done
            assert proc.returncode == 0 and len(ids) == PLANNED, (proc.returncode, ids, err[-3000:])
            break
        now = episodes.read_bytes()
        assert now.startswith(before), (before[-300:], now[-300:])
        if sig == signal.SIGKILL:
            assert proc.returncode == -signal.SIGKILL, (proc.returncode, err[-3000:])
            if mid_write:
                assert now[-1:] != b"\n", now[-300:]  # half a record on disk: readers must skip it
                assert len(ids) == len(_problem_ids_of(before)) + int(hold["DRIVER_HOLD_WRITE"]) - 1, ids
                torn += 1
        else:
            assert proc.returncode == 130 and "Traceback" not in err and "interrupted" in err, err[-3000:]
            if mid_write:
                # the interrupted write was taken back: only whole records were added (the tail may be a
                # torn line an earlier kill -9 left, which the next whole record starts a new line after)
                assert now == before or now.endswith(b"\n"), now[-300:]
                assert len(ids) == len(_problem_ids_of(before)) + int(hold["DRIVER_HOLD_WRITE"]) - 1, ids
                clean_interrupts += 1
    assert torn >= 1 and clean_interrupts >= 1, (torn, clean_interrupts)
    final = subprocess.run(_argv(run_dir), cwd=tmp_path, env=base_env, capture_output=True, text=True, timeout=900)
    assert final.returncode == 0, final.stderr[-3000:]
    ids = _problem_ids(episodes)
    assert sorted(ids) == [f"p{i:02d}" for i in range(1, PLANNED + 1)], ids
    keys = [r["key"] for r in read_jsonl(episodes)]
    assert len(set(keys)) == PLANNED
