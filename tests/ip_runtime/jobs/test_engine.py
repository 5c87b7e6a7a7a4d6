"""The job engine: pending items and reruns of infrastructure errors (retry_errors), a parse failure counted as a result, and the circuit breaker (completion order, resets, room for workers once an answer arrived). The job engine: a run directory of another config is refused, workers run episodes at the same time, and Ctrl-C lets the running episodes write their records while the queued ones never start."""

from __future__ import annotations

import os
import sys
from pathlib import Path
import pytest
from support.netutil import NO_LOOPBACK, loopback_ok
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.records.episode import INFRASTRUCTURE  # noqa: E402
from ip_runtime.run.job import (Breaker, run)
from support.configs import composed  # noqa: E402
from support.loopback import FlakyLLM  # noqa: E402
from support.scripted import scripted_lm  # noqa: E402
from support.records import _rec
from support.endpoint_runs import lines
from support.endpoint_runs import overrides
from ip_runtime.records.episode import read_jsonl
from support.loopback import LoopbackLLM
import threading
import time
from ip_runtime.domains import load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.generators import generate
from support.scripted import oracle_factory, oracle_for
from support.records import keys


@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
def test_retry_errors_false_keeps_the_records_as_they_are(tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    with FlakyLLM(script=["500", "500"]) as flaky:
        run(composed(overrides(flaky.api_base, run_dir, 3, 1)))
    assert sum(1 for r in lines(run_dir) if r["error"]) == 2
    with FlakyLLM() as healthy:
        s = run(composed(overrides(healthy.api_base, run_dir, 3, 1, "retry_errors=false")))
        assert healthy.requests == 0
    assert (s.done, s.skipped, s.retried) == (0, 3, 0) and len(lines(run_dir)) == 3

@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
def test_a_parse_failure_is_a_result_not_an_infrastructure_error(tmp_path: Path) -> None:
    """An answer that is no JSON is the model's: the episode ran (and failed), it is not retried."""
    run_dir = tmp_path / "run"
    with FlakyLLM(script=["garbage"] * 50) as srv:
        s = run(composed(overrides(srv.api_base, run_dir, 2, 1)))
    recs = lines(run_dir)
    assert s.infrastructure_errors == 0 and len(recs) == 2 and not any(r["success"] for r in recs)
    with FlakyLLM() as srv:
        again = run(composed(overrides(srv.api_base, run_dir, 2, 1)))
    assert (again.done, again.retried) == (0, 0)

@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
def test_the_breaker_counts_in_completion_order_and_resets_on_an_episode_that_ran() -> None:
    b = Breaker(3)
    down = _rec("p01", error=f"{INFRASTRUCTURE}LMServerError: 500")
    assert b.room(8) == 3  # nothing known yet: at most lm.breaker at once
    b.record(down)
    b.record(down)
    assert (b.tripped, b.room(8)) == (False, 1)
    b.record(_rec("p02"))  # one that ran resets the count and restores the workers
    assert (b.streak, b.room(8)) == (0, 8)
    for _ in range(3):
        b.record(down)
    assert b.tripped and "LMServerError: 500" in b.message(4)
    off = Breaker(0)
    for _ in range(10):
        off.record(down)
    assert not off.tripped and off.room(8) == 8

@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
def test_the_breaker_learns_the_endpoint_is_alive_from_the_first_answered_call() -> None:
    b = Breaker(5)
    assert b.room(8) == 5
    b.answered()  # a call got an answer: every worker may run, before any episode ended
    assert (b.healthy, b.room(8), b.tripped) == (True, 8, False)
    b.record(_rec("p01", error=f"{INFRASTRUCTURE}LMServerError: 500"))  # unknown again
    assert (b.healthy, b.room(8)) == (False, 4)

@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
def test_every_worker_runs_after_the_first_answered_call(tmp_path: Path) -> None:
    """8 workers, lm.breaker=5: five episodes start; once one request is answered, the other three start
    (before any episode has ended), so a job of equal episodes does not run in two rounds."""
    import threading

    count, out = 8, {}
    args = [a for a in overrides("", tmp_path, count, 8) if not a.startswith(("lm.api_base=", "lm.timeout_s="))]
    with FlakyLLM() as srv:
        srv.hold()  # every request waits in the server until the test lets it through
        job = threading.Thread(target=lambda: out.update(
            s=run(composed([*args, f"lm.api_base={srv.api_base}", "lm.timeout_s=300"]))), daemon=True)
        job.start()
        try:
            assert srv.wait_held(5, arrived=5, timeout=120), "five episodes did not start"
            srv.allow(1)  # one answer; that episode's next request and three new episodes' first ones arrive
            assert srv.wait_held(8, arrived=9, timeout=60), \
                f"{srv.requests} requests: the other episodes waited for an episode to end"
        finally:
            srv.release()
            job.join(600)
    assert out["s"].done == count and out["s"].infrastructure_errors == 0

@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
def test_the_breaker_in_process_with_one_worker(tmp_path: Path, monkeypatch) -> None:
    def down(step, inputs):
        raise ConnectionRefusedError("connection refused by 127.0.0.1:9")

    cfg = composed(["method=no_validator", "count=8", "translate=false", "cache=false", "progress=false",
                    f"run_dir={tmp_path}", "lm.breaker=2"])
    s = run(cfg, lm_factory=lambda writer: scripted_lm(down, writer)[0])
    assert (s.done, s.not_started, s.infrastructure_errors) == (2, 6, 2) and s.stopped
    assert len(lines(tmp_path)) == 2


@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
def test_workers_run_episodes_at_once(tmp_path: Path) -> None:
    """8 workers keep 8 requests in flight at once, and every episode is recorded once.

    Nothing here is timed, so a busy machine cannot fail it: the server holds the first requests until 8
    are in flight at once (then answers everything at once); if the workers did not overlap, 8 would
    never be in flight and the test fails when the wait gives up. The speed-up itself (6.3-6.5x against a
    0.25 s endpoint, where the episodes' lengths allow 7.2x) is measured by benchmarks/bench_harness.py.
    """
    import threading
    import time

    from ip_runtime.run.job import run

    run_dir = tmp_path / "w8"
    # the breaker is off: until a call is answered it lets at most lm.breaker (5) start (tests/test_campaign.py),
    # and here no call is answered before 8 are in flight
    with LoopbackLLM(delay_s=0.0, max_requests=1000, lifetime_s=900, hold=lambda body: True) as srv:

        def release_when_8_wait() -> None:
            deadline = time.monotonic() + 300  # bounds a broken run only: the wait ends at the event
            while srv.concurrent < 8 and time.monotonic() < deadline:
                time.sleep(0.01)
            srv.release()

        releaser = threading.Thread(target=release_when_8_wait, daemon=True)
        releaser.start()
        job = composed(["lm=vllm", f"lm.api_base={srv.api_base}", "method=no_validator", "count=8", "workers=8",
                        "translate=false", "cache=false", "progress=false", f"run_dir={run_dir}", "lm.breaker=0"],
                       hydra=True)
        summary = run(job)
        releaser.join()
        assert summary.done == 8
        assert srv.max_concurrent == 8  # one request per worker at once: no more (none lost), no fewer
    keys = [r["key"] for r in read_jsonl(run_dir / "episodes.jsonl")]
    assert len(keys) == 8 and len(set(keys)) == 8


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
