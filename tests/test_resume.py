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

from ip_runtime.records import read_jsonl
from ip_runtime.report import load_records

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
sys.path.insert(0, str(REPO / "benchmarks"))
from loopback_llm import LoopbackLLM  # noqa: E402

PLANNED = 6


def _ip_run(api_base: str, run_dir: Path) -> list[str]:
    return [str(BIN / "ip-run"), "lm=vllm", f"lm.api_base={api_base}", "lm.num_retries=0", "method=no_validator",
            f"count={PLANNED}", "translate=false", "cache=false", "progress=false", f"hydra.run.dir={run_dir}"]


def _keys(path: Path) -> list[str]:
    return [r["key"] or "/".join(str(r[k]) for k in ("domain", "n", "problem_id", "method", "model", "seed"))
            for r in read_jsonl(path)]


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT], ids=["kill-9", "ctrl-c"])
def test_kill_midway_then_resume(sig: signal.Signals, tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    episodes = run_dir / "episodes.jsonl"
    env = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
    # 4 calls an episode at 0.4 s each: an episode takes about 1.6 s, the run about 10 s
    with LoopbackLLM(delay_s=0.4, max_requests=500, lifetime_s=300) as srv:
        proc = subprocess.Popen(_ip_run(srv.api_base, run_dir), cwd=tmp_path, env=env, start_new_session=True,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 120
            while not (episodes.exists() and _keys(episodes)):
                assert proc.poll() is None, f"ip-run ended early: {proc.stderr.read()[-2000:]}"
                assert time.monotonic() < deadline, "no episode record within 120 s"
                time.sleep(0.05)
            os.killpg(proc.pid, sig)
            proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
        before = _keys(episodes)
        assert 1 <= len(before) < PLANNED, before
        # a write torn by the kill: half a record, no newline
        whole = episodes.read_bytes().splitlines(keepends=True)[0]
        with episodes.open("ab") as fh:
            fh.write(whole[: len(whole) // 2])
        assert _keys(episodes) == before  # the torn line is invisible to a reader

        again = subprocess.run(_ip_run(srv.api_base, run_dir), cwd=tmp_path, env=env, capture_output=True,
                               text=True, timeout=300)
    assert again.returncode == 0, again.stderr[-3000:]
    assert f"{PLANNED - len(before)} episode(s) run, {len(before)} already done" in again.stdout
    after = _keys(episodes)
    assert len(after) == PLANNED
    assert not [k for k, c in Counter(after).items() if c > 1]
    assert after[: len(before)] == before  # finished episodes kept, not rerun
    assert len(load_records([run_dir])) == PLANNED
