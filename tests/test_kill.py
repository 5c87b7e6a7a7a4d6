"""Kill ``ip-run`` again and again at random moments (SIGKILL and SIGINT, some in the middle of a record
write) and rerun it into the same directory: after every kill the records are a subset of the planned
episodes with none twice, and the final rerun leaves exactly the planned episodes, each once.

The model is the scripted oracle of tests/fakes.py behind the real entry point (tests/run_driver.py);
each call takes a few milliseconds and each record write is split in two with a pause between, so that
a kill can be aimed at the middle of a write.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

from ip_runtime.records import read_jsonl

TESTS = Path(__file__).resolve().parent
REPO = TESTS.parent
PLANNED = 6
SEED = int(os.environ.get("IP_KILL_SEED", "10"))
ROUNDS = int(os.environ.get("IP_KILL_ROUNDS", "4"))


def _argv(run_dir: Path) -> list[str]:
    return [sys.executable, str(TESTS / "run_driver.py"), "method=inverse_prompt", f"count={PLANNED}",
            "translate=false", "cache=false", "progress=false", f"hydra.run.dir={run_dir}"]


def _problem_ids(episodes: Path) -> list[str]:
    return [r["problem_id"] for r in read_jsonl(episodes)]


def test_random_kills_lose_and_duplicate_nothing(tmp_path: Path) -> None:
    rng = random.Random(SEED)
    run_dir = tmp_path / "run"
    episodes = run_dir / "episodes.jsonl"
    marker = tmp_path / "writing"
    env = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True", "PYTHONPATH": f"{REPO}{os.pathsep}{TESTS}",
           "DRIVER_DELAY_S": "0.004", "DRIVER_SLOW_WRITE_S": "0.4", "DRIVER_WRITING": str(marker)}
    # alternate the signal; every other round aims at the middle of a record write
    plan = [(signal.SIGKILL if i % 2 == 0 else signal.SIGINT, i % 4 in (0, 3)) for i in range(ROUNDS)]
    torn = clean_interrupts = 0
    seen: list[str] = []
    for sig, mid_write in plan:
        marker.unlink(missing_ok=True)
        before = episodes.read_bytes() if episodes.exists() else b""
        proc = subprocess.Popen(_argv(run_dir), cwd=tmp_path, env=env, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            if mid_write:
                deadline = time.monotonic() + 60
                while not marker.exists() and proc.poll() is None:
                    assert time.monotonic() < deadline, "no record write within 60 s"
                    time.sleep(0.01)
            else:
                time.sleep(rng.uniform(0.2, 4.0))
            if proc.poll() is None:
                os.killpg(proc.pid, sig)
            _, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        ids = _problem_ids(episodes)
        assert not [k for k, c in Counter(ids).items() if c > 1], ids
        assert set(ids) <= {f"p{i:02d}" for i in range(1, PLANNED + 1)}
        assert ids[: len(seen)] == seen  # nothing written before is lost or rewritten
        seen = ids
        if mid_write and marker.exists() and episodes.exists():
            if sig == signal.SIGKILL:
                tail = episodes.read_bytes()[-1:]
                torn += tail != b"\n"  # half a record on disk: readers must skip it
            else:
                assert proc.returncode == 130 and "Traceback" not in err, err[-3000:]
                now = episodes.read_bytes()
                # the interrupted write was taken back: only whole records were added (the tail may be a
                # torn line an earlier kill -9 left, which the next whole record starts a new line after)
                assert now.startswith(before) and (now == before or now.endswith(b"\n")), now[-300:]
                clean_interrupts += 1
    assert torn >= 1 and clean_interrupts >= 1, (torn, clean_interrupts)
    env.pop("DRIVER_SLOW_WRITE_S")
    final = subprocess.run(_argv(run_dir), cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert final.returncode == 0, final.stderr[-3000:]
    ids = _problem_ids(episodes)
    assert sorted(ids) == [f"p{i:02d}" for i in range(1, PLANNED + 1)], ids
    keys = [r["key"] for r in read_jsonl(episodes)]
    assert len(set(keys)) == PLANNED
