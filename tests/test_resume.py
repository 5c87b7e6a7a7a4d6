"""A run killed midway and rerun into the same directory holds exactly the planned episodes, none twice;
a torn last line (a kill in the middle of a write) corrupts neither the file nor a later read."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pytest

from ip_runtime.records.episode import read_jsonl
from procutil import default_sigint
from ip_runtime.report.tables import load_records
from support.loopback import LoopbackLLM

BIN = Path(sys.executable).parent

PLANNED = 6


def _ip_run(api_base: str, run_dir: Path) -> list[str]:
    return [str(BIN / "ip-run"), "lm=vllm", f"lm.api_base={api_base}", "lm.num_retries=0", "method=no_validator",
            f"count={PLANNED}", "translate=false", "cache=false", "progress=false", f"hydra.run.dir={run_dir}"]


def _keys(path: Path) -> list[str]:
    return [r["key"] or "/".join(str(r[k]) for k in ("domain", "n", "problem_id", "method", "model", "seed"))
            for r in read_jsonl(path)]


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
