"""ip-run killed (kill -9, or Ctrl-C, which exits 130 without a traceback) at chosen points of its work and rerun into
the same directory: after its first record, at random model calls and in the middle of a record write (held there by
tests/support/run_driver.py or a loopback server, so the kill lands where meant however busy the machine), and in the
middle of a rerun that heals infrastructure errors. Nothing written is lost or duplicated, torn lines are skipped, and
the next run completes exactly the planned episodes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from support.configs import TESTS_DIR
from support.netutil import NO_LOOPBACK, loopback_ok

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import random
import signal
import time
from collections import Counter

from support.configs import composed  # noqa: E402
from support.endpoint_runs import ip_run, lines, overrides
from support.loopback import (
    FlakyLLM,  # noqa: E402
    LoopbackLLM,
)
from support.procutil import default_sigint

from ip_runtime.records.episode import INFRASTRUCTURE, read_episode_records, read_jsonl  # noqa: E402
from ip_runtime.report.tables import load_records
from ip_runtime.run.job import run


@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
@pytest.mark.subprocess
def test_kill_9_in_the_middle_of_a_rerun_that_heals_loses_and_duplicates_nothing(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    count, infra = 6, 4
    with FlakyLLM(script=["500"] * infra) as flaky:
        run(composed(overrides(flaky.api_base, run_dir, count, 2, "lm.breaker=0")))
    assert sum(1 for r in lines(run_dir) if r["error"]) == infra and len(lines(run_dir)) == count

    with FlakyLLM() as healthy:
        healthy.hold()
        p = ip_run(overrides(healthy.api_base, run_dir, count, 1, "lm.breaker=0"))
        try:
            # let requests through one at a time until a healed record is on disk and the next episode's
            # request is held: with one worker, while a request is held every earlier record is written
            assert healthy.wait_held(1, arrived=1), "the rerun never sent a request"
            n = 1
            while len(lines(run_dir)) == count:
                healthy.allow(1)
                n += 1
                assert healthy.wait_held(1, arrived=n), "the rerun did not send its next request"
            assert len(lines(run_dir)) == count + 1
            p.kill()  # SIGKILL in the middle of the next retried episode (its request is held)
            p.communicate(timeout=60)
        finally:
            if p.poll() is None:
                p.kill()
                p.communicate(timeout=60)
    assert p.returncode == -9
    mid = read_episode_records([run_dir / "episodes.jsonl"])
    assert len(mid) == count and mid.not_run == infra - 1 and mid.superseded == 1

    with FlakyLLM() as healthy:
        s = run(composed(overrides(healthy.api_base, run_dir, count, 2, "lm.breaker=0")))
    assert (s.done, s.retried) == (infra - 1, infra - 1)
    every = lines(run_dir)
    assert len(every) == count + infra  # each outage retried once: nothing lost, nothing twice
    ran = [r for r in every if not (r["error"] or "").startswith(INFRASTRUCTURE)]
    assert len(ran) == len({r["key"] for r in ran}) == count
    from ip_runtime.view import collect

    view = collect([run_dir])
    assert len(view.episodes) == len({e.key for e in view.episodes}) == count
    assert not any(e.record.not_run for e in view.episodes) and view.superseded == infra


TESTS = TESTS_DIR

REPO = TESTS.parent

PLANNED = 6

SEED = int(os.environ.get("IP_KILL_SEED", "10"))

ROUNDS = int(os.environ.get("IP_KILL_ROUNDS", "4"))

def _argv(run_dir: Path) -> list[str]:
    return [sys.executable, str(TESTS / "support" / "run_driver.py"), "method=inverse_prompt", f"count={PLANNED}",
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

@pytest.mark.subprocess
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


BIN = Path(sys.executable).parent

def _ip_run(api_base: str, run_dir: Path) -> list[str]:
    return [str(BIN / "ip-run"), "lm=vllm", f"lm.api_base={api_base}", "lm.num_retries=0", "method=no_validator",
            f"count={PLANNED}", "translate=false", "cache=false", "progress=false", f"hydra.run.dir={run_dir}"]

def _keys(path: Path) -> list[str]:
    return [r["key"] or "/".join(str(r[k]) for k in ("domain", "n", "problem_id", "method", "model", "seed"))
            for r in read_jsonl(path)]

@pytest.mark.subprocess
@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["kill-9", "ctrl-c"])
def test_kill_midway_then_resume(sig: signal.Signals, tmp_path: Path) -> None:
    """Decided by events: the loopback server holds the first request that comes after the first episode
    record is on disk (the first model call of the second episode) until the test has killed `ip-run`, so
    the kill lands midway however busy the machine is; a Ctrl-C there (waiting for an answer) exits 130."""
    run_dir = tmp_path / "run"
    episodes = run_dir / "episodes.jsonl"
    env = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}

    def after_the_first_record(body: dict) -> bool:
        return episodes.exists() and bool(_keys(episodes))

    with LoopbackLLM(delay_s=0.0, max_requests=500, lifetime_s=300, hold=after_the_first_record) as srv:
        proc = subprocess.Popen(_ip_run(srv.api_base, run_dir), cwd=tmp_path, env=env, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                preexec_fn=default_sigint)
        try:
            deadline = time.monotonic() + 300  # bounds a broken run only: the wait ends at the event
            while not srv.holding.wait(0.05):
                assert proc.poll() is None, f"ip-run ended early: {proc.stderr.read()[-2000:]}"
                assert time.monotonic() < deadline, "no request after the first episode record within 300 s"
            os.killpg(proc.pid, sig)
            _, err = proc.communicate(timeout=300)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        srv.hold = None
        srv.release()
        if sig == signal.SIGINT:
            assert proc.returncode == 130 and "Traceback" not in err and "interrupted" in err, err[-3000:]
        else:
            assert proc.returncode == -signal.SIGKILL
        before = _keys(episodes)
        assert len(before) == 1, before  # the first episode; the second was waiting for its first answer
        # a write torn by the kill: half a record, no newline
        whole = episodes.read_bytes().splitlines(keepends=True)[0]
        with episodes.open("ab") as fh:
            fh.write(whole[: len(whole) // 2])
        assert _keys(episodes) == before  # the torn line is invisible to a reader

        again = subprocess.run(_ip_run(srv.api_base, run_dir), cwd=tmp_path, env=env, capture_output=True,
                               text=True, timeout=900)  # bounds a hang only
    assert again.returncode == 0, again.stderr[-3000:]
    assert f"{PLANNED - len(before)} episode(s) run, {len(before)} already done" in again.stdout
    after = _keys(episodes)
    assert len(after) == PLANNED
    assert not [k for k, c in Counter(after).items() if c > 1]
    assert after[: len(before)] == before  # finished episodes kept, not rerun
    assert len(load_records([run_dir])) == PLANNED
