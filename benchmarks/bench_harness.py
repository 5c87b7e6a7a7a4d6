"""Benchmark of the episode harness (prints figures; no assertions).

(a) Overhead per episode: the runner's plain function `ip_runtime.run.job.run` with a zero-latency
    scripted model (an in-process DSPy engine, no HTTP), per method: everything an episode costs that is
    not the model (prompt formatting, parsing, the simulator, validation, records, transcripts).
(b) Throughput: an 8-episode job against a loopback OpenAI-compatible endpoint that answers every request
    after a fixed delay (0.25 s), through the real `lm=vllm` path (litellm, HTTP), with ``workers=1`` and
    ``workers=K`` and the default breaker (``lm.breaker=5``, then 0 for comparison); cache off. Episodes
    plan `--plan-length` actions (11 calls each). Prints the wall time of `run` and the window from the
    first request to the last reply (from the transcripts), and the speed-up over that window (target: 8
    workers >= 7x; the breaker learns the endpoint is alive from the first answered call).

Both use the ground-truth PDDL (``translate=false``): the canned answers cannot translate a task, and the
benchmark is about the loop, not the model. Loopback only; the server has a request budget and stops
by itself.

    .venv/bin/python benchmarks/bench_harness.py [--episodes 8] [--delay 0.25] [--workers 8] [--quick]
    .venv/bin/python benchmarks/bench_harness.py --throughput-only
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from support.loopback import LoopbackLLM  # noqa: E402

METHODS = ("no_validator", "external_validator", "self_correction", "inverse_prompt")


def compose_run(overrides: list[str]):
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(REPO / "conf"), version_base=None):
            return compose("config", overrides=overrides)
    finally:
        GlobalHydra.instance().clear()


def bench_overhead(tmp: Path, episodes: int) -> list[dict]:
    from ip_runtime.run.job import run
    from support.scripted import loopback_answers, scripted_factory

    rows = []
    for method in ("warmup", *METHODS):  # the first run pays for imports and caches: not counted
        # the loopback server's canned answers, in-process: the scripted engine, no HTTP
        factory = scripted_factory(respond=loopback_answers(), name="canned")
        m, count = ("no_validator", 1) if method == "warmup" else (method, episodes)
        cfg = compose_run([f"method={m}", f"count={count}", "translate=false", "cache=false",
                           "progress=false", f"run_dir={tmp / 'overhead' / method}"])
        t0 = time.perf_counter()
        summary = run(cfg, lm_factory=factory)
        wall = time.perf_counter() - t0
        if method == "warmup":
            continue
        calls = sum(r.lm_calls for r in summary.rows)
        rows.append({"method": method, "episodes": summary.done, "calls": calls, "wall_s": wall,
                     "ms_per_episode": 1000 * wall / max(1, summary.done),
                     "ms_per_call": 1000 * wall / max(1, calls)})
    return rows


def _window(run_dir: Path) -> float:
    """Seconds from the first request sent to the last reply, from a run's transcripts."""
    import datetime

    ends, starts = [], []
    for line in (run_dir / "transcripts.jsonl").read_text(encoding="utf-8").splitlines():
        rec = json.loads(line)
        end = datetime.datetime.fromisoformat(rec["ts"]).timestamp()
        ends.append(end)
        starts.append(end - float(rec.get("latency_s") or 0.0))
    return max(ends) - min(starts) if ends else 0.0


def bench_throughput(tmp: Path, episodes: int, delay: float, workers: int, method: str, plan_length: int) -> dict:
    from ip_runtime.run.job import run

    out: dict[str, Any] = {"method": method, "episodes": episodes, "delay_s": delay, "workers": workers}
    with LoopbackLLM(delay_s=delay, max_requests=50_000, lifetime_s=1800, plan_length=plan_length) as srv:
        def one(k: int, count: int, tag: str, *extra: str) -> tuple[float, float, int]:
            run_dir = tmp / "throughput" / tag
            cfg = compose_run(["lm=vllm", f"lm.api_base={srv.api_base}", f"method={method}", f"count={count}",
                               f"workers={k}", "translate=false", "cache=false", "progress=false",
                               f"run_dir={run_dir}", *extra])
            r0 = srv.requests
            t0 = time.perf_counter()
            run(cfg)
            return time.perf_counter() - t0, _window(run_dir), srv.requests - r0

        one(1, 1, "warmup")  # imports litellm and opens the first connection outside the timings
        out["wall_1"], out["window_1"], out["calls_1"] = one(1, episodes, "w1")
        srv.max_concurrent = 0
        out[f"wall_{workers}"], out[f"window_{workers}"], out[f"calls_{workers}"] = one(workers, episodes, f"w{workers}")
        out["max_concurrent_requests"] = srv.max_concurrent
        out["wall_off"], out["window_off"], _ = one(workers, episodes, f"w{workers}-off", "lm.breaker=0")
    out["speedup"] = out["window_1"] / out[f"window_{workers}"]
    out["speedup_wall"] = out["wall_1"] / out[f"wall_{workers}"]
    out["speedup_off"] = out["window_1"] / out["window_off"]
    out["ideal_wall_1"] = out["calls_1"] * delay
    # the best any scheduler can do: no faster than the longest episode, nor than the calls spread evenly
    per_episode = [json.loads(line)["lm_calls"] for line in
                   (tmp / "throughput" / "w1" / "episodes.jsonl").read_text(encoding="utf-8").splitlines()]
    out["calls_per_episode"] = per_episode
    out["ideal_speedup"] = sum(per_episode) / max(max(per_episode), sum(per_episode) / workers)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=8, help="episodes per throughput run (default 8)")
    ap.add_argument("--overhead-episodes", type=int, default=10, help="episodes per method for (a) (default 10)")
    ap.add_argument("--delay", type=float, default=0.25, help="loopback answer delay, seconds (default 0.25)")
    ap.add_argument("--plan-length", type=int, default=10, help="actions the loopback plans before (done) (default 10)")
    ap.add_argument("--throughput-only", action="store_true", help="only (b)")
    ap.add_argument("--target", type=float, default=0.9,
                    help="the share of the best reachable speed-up (b) is to reach (default 0.9)")
    ap.add_argument("--workers", type=int, default=8, help="workers to compare with 1 (default 8)")
    ap.add_argument("--method", default="no_validator", choices=METHODS, help="method of (b) (default no_validator)")
    ap.add_argument("--quick", action="store_true", help="small sizes, for a smoke check")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON too")
    args = ap.parse_args(argv)
    if args.quick:
        args.episodes, args.overhead_episodes, args.delay = 8, 3, 0.1
    logging.basicConfig(level=logging.ERROR)

    with tempfile.TemporaryDirectory(prefix="bench-harness-") as d:
        tmp = Path(d)
        overhead = [] if args.throughput_only else bench_overhead(tmp, args.overhead_episodes)
        if overhead:
            print(f"(a) harness overhead, zero-latency scripted model, {args.overhead_episodes} episodes per method "
                  f"(translate=false)")
            print(f"    {'method':<20} {'episodes':>8} {'LM calls':>9} {'ms/episode':>11} {'ms/call':>8}")
        for r in overhead:
            print(f"    {r['method']:<20} {r['episodes']:>8} {r['calls']:>9} {r['ms_per_episode']:>11.1f} "
                  f"{r['ms_per_call']:>8.2f}")
        k = args.workers
        print(f"(b) throughput against a loopback endpoint answering after {args.delay:.3f} s: "
              f"{args.episodes} episodes of {args.method}, lm=vllm, cache off")
        tp = bench_throughput(tmp, args.episodes, args.delay, k, args.method, args.plan_length)
        print(f"    workers=1: {tp['window_1']:7.2f} s first request to last reply ({tp['wall_1']:.2f} s run) for "
              f"{tp['calls_1']} calls ({tp['ideal_wall_1']:.2f} s of pure delay)")
        print(f"    workers={k}: {tp[f'window_{k}']:7.2f} s first request to last reply ({tp[f'wall_{k}']:.2f} s run) for "
              f"{tp[f'calls_{k}']} calls (up to {tp['max_concurrent_requests']} requests in flight), lm.breaker=5")
        print(f"    workers={k}: {tp['window_off']:7.2f} s first request to last reply ({tp['wall_off']:.2f} s run), "
              "lm.breaker=0")
        print(f"    speed-up {tp['speedup']:.2f}x with {k} workers and the default breaker ({tp['speedup_wall']:.2f}x "
              f"over the whole run; {tp['speedup_off']:.2f}x with lm.breaker=0)")
        cpe, share = tp["calls_per_episode"], tp["speedup"] / tp["ideal_speedup"]
        verdict = "meets" if share >= args.target else "misses"
        print(f"    the best a scheduler can reach here is {tp['ideal_speedup']:.2f}x (episodes of {min(cpe)} to "
              f"{max(cpe)} calls, {sum(cpe)} in all): {share:.0%} of it with the default breaker ({verdict} the "
              f"target of {args.target:.0%}), {tp['speedup_off'] / tp['ideal_speedup']:.0%} with lm.breaker=0")
        if args.json:
            print(json.dumps({"overhead": overhead, "throughput": tp}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
