"""The framework's own CPU per LM call and per episode, through the real litellm path (prints figures).

A loopback OpenAI-compatible endpoint that answers at once (`LoopbackLLM` of tests/support/loopback.py,
delay 0) runs in a child
process, so its CPU is not this process's; this process runs, with one worker and the DSPy cache off:

(1) litellm alone: ``litellm.completion`` with the same kind of request (the floor of the wire path);
(2) one typed step: ``dspy.Predict`` through `build_lm("vllm")` (DSPy's adapter, our LM layer, litellm);
(3) ip-run: `ip_runtime.run.job.run` on `--episodes` episodes (the whole loop: program, simulator,
    scorer, records, transcripts, the job engine).

Each figure is the CPU time of this process (`time.process_time`: user + system, every thread) over the
calls it made, after a warm-up (imports, the first connection). With an endpoint that answers at once, the
wall time per call is about the CPU per call on a quiet machine: what a latency-bound job adds to each call.

    .venv/bin/python benchmarks/bench_call_cpu.py [--episodes 8] [--calls 40] [--method no_validator]
    .venv/bin/python benchmarks/bench_call_cpu.py --no-format-cache     # the A/B of adapter.py's cache
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


class ServerProcess:
    """`LoopbackLLM` in a child process (its CPU is not ours); stopped on leaving the block."""

    def __init__(self, delay: float = 0.0, plan_length: int = 10, lifetime_s: float = 900.0) -> None:
        self.args = [sys.executable, "-c",
                     "import sys, time; sys.path.insert(0, sys.argv[1]); from support.loopback import LoopbackLLM; "
                     "srv = LoopbackLLM(delay_s=float(sys.argv[2]), plan_length=int(sys.argv[3]), "
                     "lifetime_s=float(sys.argv[4]), max_requests=1_000_000).start(); "
                     "print(srv.api_base, flush=True); time.sleep(float(sys.argv[4]))",
                     str(REPO / "tests"), str(delay), str(plan_length), str(lifetime_s)]
        self.proc: subprocess.Popen | None = None
        self.api_base = ""

    def __enter__(self) -> "ServerProcess":
        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
        assert self.proc.stdout is not None
        self.api_base = self.proc.stdout.readline().strip()
        if not self.api_base.startswith("http://127.0.0.1:"):
            self.proc.kill()
            raise RuntimeError(f"the loopback server did not start: {self.api_base!r}")
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait(timeout=30)


def _measure(fn, calls_of) -> dict:
    c0, t0 = time.process_time(), time.perf_counter()
    result = fn()
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    calls = calls_of(result)
    return {"calls": calls, "cpu_s": cpu, "wall_s": wall, "cpu_ms_per_call": 1000 * cpu / max(1, calls),
            "wall_ms_per_call": 1000 * wall / max(1, calls), "result": result}


def bench_litellm(api_base: str, calls: int) -> dict:
    import litellm

    messages = [{"role": "system", "content": "Your output fields are:\n1. `action` (str): the next action"},
                {"role": "user", "content": "[[ ## current_state ## ]]\n[\"(arm-empty)\"]\n\nRespond with JSON."}]

    def go(n: int) -> int:
        for _ in range(n):
            litellm.completion(model="hosted_vllm/loopback", api_base=api_base, api_key="x", messages=messages,
                               max_tokens=64, temperature=0.0)
        return n

    go(2)
    return _measure(lambda: go(calls), lambda n: n)


def bench_predict(api_base: str, calls: int) -> dict:
    import dspy

    from ip_runtime.lm import TypedJSONAdapter, build_lm
    from ip_runtime.lm.probe import PickFact

    lm = build_lm("vllm", api_base=api_base, cache=False, num_retries=0)
    predict = dspy.Predict(PickFact)

    def go(n: int) -> int:
        with dspy.context(lm=lm, adapter=TypedJSONAdapter()):
            for i in range(n):
                try:
                    predict(state=f"call {i}: b1 is on b2; the hand is empty", config={"max_tokens": 64})
                except Exception:  # an answer that does not parse still made its call
                    pass
        return n

    go(2)
    return _measure(lambda: go(calls), lambda n: n)


def bench_episodes(api_base: str, episodes: int, method: str, tmp: Path) -> dict:
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    from ip_runtime.run.job import run

    def cfg(count: int, tag: str):
        GlobalHydra.instance().clear()
        with initialize_config_dir(config_dir=str(REPO / "conf"), version_base=None):
            return compose("config", overrides=[
                "lm=vllm", f"lm.api_base={api_base}", f"method={method}", f"count={count}", "workers=1",
                "translate=false", "cache=false", "progress=false", f"run_dir={tmp / tag}"])

    run(cfg(1, "warmup"))
    out = _measure(lambda: run(cfg(episodes, "run")), lambda s: sum(r.lm_calls for r in s.rows))
    summary = out.pop("result")
    out["episodes"] = summary.done
    out["cpu_ms_per_episode"] = 1000 * out["cpu_s"] / max(1, summary.done)
    out["wall_ms_per_episode"] = 1000 * out["wall_s"] / max(1, summary.done)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=8, help="episodes of (3) (default 8)")
    ap.add_argument("--calls", type=int, default=40, help="calls of (1) and (2) (default 40)")
    ap.add_argument("--method", default="no_validator", help="method of (3) (default no_validator)")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON too")
    ap.add_argument("--no-format-cache", action="store_true",
                    help="build the response format on every call, as dspy.JSONAdapter does (the A/B of the "
                         "cache in ip_runtime/lm/adapter.py)")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    if args.no_format_cache:
        import dspy

        from ip_runtime.lm import TypedJSONAdapter

        TypedJSONAdapter._prepare_response_format = dspy.JSONAdapter._prepare_response_format  # type: ignore[method-assign]
    with ServerProcess() as srv, tempfile.TemporaryDirectory(prefix="bench-call-cpu-") as d:
        lite = bench_litellm(srv.api_base, args.calls)
        lite.pop("result")
        pred = bench_predict(srv.api_base, args.calls)
        pred.pop("result")
        eps = bench_episodes(srv.api_base, args.episodes, args.method, Path(d))
    print(f"CPU of this process per LM call, zero-latency loopback endpoint in another process (load "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; response-format cache "
          f"{'off' if args.no_format_cache else 'on'})")
    print(f"    {'path':<44} {'calls':>6} {'CPU ms/call':>12} {'wall ms/call':>13}")
    for name, r in (("(1) litellm.completion", lite), ("(2) dspy.Predict via build_lm('vllm')", pred),
                    (f"(3) ip-run {args.method}, {eps['episodes']} episodes", eps)):
        print(f"    {name:<44} {r['calls']:>6} {r['cpu_ms_per_call']:>12.1f} {r['wall_ms_per_call']:>13.1f}")
    print(f"    per episode (3): {eps['cpu_ms_per_episode']:.0f} ms CPU, {eps['wall_ms_per_episode']:.0f} ms wall, "
          f"{eps['calls'] / max(1, eps['episodes']):.1f} calls")
    if args.json:
        print(json.dumps({"litellm": lite, "predict": pred, "episodes": eps}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
