"""ip-verify against failing loopback endpoints: an endpoint that is down exits 3, a dead one stops the job at the
breaker (whatever the workers) and the rest is judged once it is back, and every infrastructure error of a flaky
endpoint is retried on a healthy one with the old records kept."""

from __future__ import annotations

import json
import os
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
from support.verify import _cli, _loopback, blocksworld_corpus, composed, records

from ip_runtime.records.episode import read_jsonl
from ip_runtime.verify import run


@pytest.mark.subprocess
def test_an_endpoint_that_is_down_exits_3(tmp_path):
    import socket

    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    small = tmp_path / "small.jsonl"
    small.write_text("".join(manifest.read_text().splitlines(keepends=True)[:3]))
    with socket.socket() as sock:  # a loopback port nothing listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    p = _cli([f"plans={small}", "method=self_correction", "lm=vllm", f"lm.api_base=http://127.0.0.1:{port}/v1",
              "lm.num_retries=0", "lm.timeout_s=5", f"hydra.run.dir={tmp_path / 'r'}", "progress=false"], tmp_path)
    assert p.returncode == 3, p.stderr[-2000:]
    assert "all 3 plan(s) ended in an infrastructure error" in p.stderr
    recs = records(tmp_path / "r")
    assert len(recs) == 3 and all(r.error.startswith("infrastructure error: ") for r in recs.values())

def _first_lines(manifest: Path, k: int, out: Path) -> Path:
    lines = manifest.read_text().splitlines(keepends=True)
    assert len(lines) >= k
    out.write_text("".join(lines[:k]))
    return out

@pytest.mark.subprocess
@pytest.mark.parametrize("workers", [2, 8])
def test_a_dead_endpoint_stops_after_the_breaker(tmp_path, workers):
    from support.loopback import FlakyLLM, refused_api_base

    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=3)
    plans, breaker = _first_lines(manifest, 12, tmp_path / "twelve.jsonl"), 5  # lm.breaker's default
    run_dir = tmp_path / "r"
    p = _cli([f"plans={plans}", *_loopback(refused_api_base()), f"workers={workers}", f"hydra.run.dir={run_dir}"],
             tmp_path)
    assert p.returncode == 3, p.stderr[-2000:]
    assert "Traceback" not in p.stderr
    errors = [x for x in p.stderr.splitlines() if x.startswith("ip-verify: error:")]
    assert len(errors) == 1, p.stderr[-2000:]
    assert f"stopped: {breaker} consecutive plans ended in infrastructure errors (lm.breaker={breaker})" in errors[0]
    assert f"{12 - breaker} plan(s) not started" in errors[0]
    lines = list(read_jsonl(run_dir / "verifications.jsonl"))  # whatever workers, at most lm.breaker at once
    assert len(lines) == breaker and all(r["error"].startswith("infrastructure error: ") for r in lines)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert (summary["done"], summary["not_started"], summary["infrastructure_errors"]) == (breaker, 12 - breaker, breaker)
    # the endpoint is back at another address: the same command judges the rest and retries the five
    with FlakyLLM() as healthy:
        s = run(composed([f"plans={plans}", *_loopback(healthy.api_base), "workers=8", f"run_dir={run_dir}"]))
    assert (s.done, s.retried, s.skipped, s.stopped, s.infrastructure_errors) == (12, breaker, 0, None, 0)
    assert {r["retry"] for r in read_jsonl(run_dir / "verifications.jsonl")} == {0, 1}

def test_a_flaky_endpoint_then_a_healthy_one_retries_every_infrastructure_error(tmp_path):
    from support.loopback import FlakyLLM

    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=3)
    plans = _first_lines(manifest, 8, tmp_path / "eight.jsonl")
    run_dir = tmp_path / "r"
    faults = ["429", "500", "reset", "truncate", "500"]  # each ends its plan (lm.num_retries=0)
    with FlakyLLM(script=list(faults)) as flaky:
        s1 = run(composed([f"plans={plans}", *_loopback(flaky.api_base), "workers=2", "lm.breaker=0",
                           f"run_dir={run_dir}"]))
        first_port = flaky.port
    assert (s1.done, s1.infrastructure_errors, s1.retried) == (8, len(faults), 0)
    broken = {r["key"] for r in read_jsonl(run_dir / "verifications.jsonl") if r["error"]}
    assert len(broken) == len(faults)
    assert all(r["error"].startswith("infrastructure error: ") and r["retry"] == 0
               for r in read_jsonl(run_dir / "verifications.jsonl") if r["error"])
    with FlakyLLM() as healthy:
        assert healthy.port != first_port
        s2 = run(composed([f"plans={plans}", *_loopback(healthy.api_base), "workers=2", "lm.breaker=0",
                           f"run_dir={run_dir}"]))
    assert (s2.done, s2.retried, s2.skipped, s2.infrastructure_errors, s2.superseded) == (
        len(faults), len(faults), 8 - len(faults), 0, len(faults))
    every = list(read_jsonl(run_dir / "verifications.jsonl"))
    assert len(every) == 8 + len(faults)  # nothing rewritten: the superseded records stay
    retried = [r for r in every if r["retry"]]
    assert {r["key"] for r in retried} == broken and all(r["retry"] == 1 and r["error"] is None for r in retried)
    latest = records(run_dir)
    assert len(latest) == 8 and all(r.error is None and r.accepted is not None for r in latest.values())
