"""Concurrent embedded-model jobs on one machine: total calls per minute at 1, 2 and 4 jobs (prints figures).

    .venv/bin/python benchmarks/bench_concurrency.py [--jobs 1 2 4] [--calls 4] [--compare]

Each job is a separate process (as under Hydra's joblib launcher) that loads SmolLM2 through
`build_lm("embedded")` and makes `--calls` typed calls (JSON adapter, grammar-constrained, DSPy cache
off) after one warm-up call. Threads are what the engine chooses by default: the process's share of the
cores, told the number of jobs through $IP_EMBEDDED_JOBS as the joblib launcher's n_jobs would. With
`--compare` the same runs are repeated with every job using all cores (the old default, lm.n_threads =
cores), which is what made three jobs on 2 cores take a median of 90 s per call.
Figures: total calls per minute over the window in which all jobs were calling, and the median call.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, os, sys, time
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import dspy
from ip_runtime.lm import build_lm
from ip_runtime.lm.probe import PickFact
calls, threads = int(sys.argv[1]), (int(sys.argv[2]) or None)
lm = build_lm("embedded", cache=False, n_threads=threads)
lm.engine.load()
predict = dspy.Predict(PickFact)
times = []
with dspy.context(lm=lm, adapter=dspy.JSONAdapter()):
    def one(i):
        try:
            predict(state=f"job {os.getpid()} call {i}: b{i % 5 + 1} is on b{(i + 1) % 5 + 1}; the hand is empty",
                    config={"max_tokens": 64})
        except Exception:
            pass
    one(-1)  # warm-up: page the weights in
    start = time.time()
    for i in range(calls):
        t = time.time()
        one(i)
        times.append(time.time() - t)
print(json.dumps({"start": start, "end": time.time(), "times": times,
                  "threads": lm.engine.model().llama.n_threads}))
"""


def run_jobs(k: int, calls: int, threads: int) -> dict:
    env = {**os.environ, "IP_EMBEDDED_JOBS": str(k), "PYTHONPATH": str(REPO), "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
    procs = [subprocess.Popen([sys.executable, "-c", CHILD, str(calls), str(threads)], stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True, env=env, cwd=REPO) for _ in range(k)]
    outs = []
    for p in procs:
        out, _ = p.communicate(timeout=3600)
        if p.returncode != 0:
            sys.exit(f"bench_concurrency: a job failed (exit {p.returncode})")
        outs.append(json.loads(out.strip().splitlines()[-1]))
    start, end = max(o["start"] for o in outs), max(o["end"] for o in outs)
    first = min(o["start"] for o in outs)
    times = [t for o in outs for t in o["times"]]
    return {"jobs": k, "threads_per_job": outs[0]["threads"], "calls": len(times),
            "calls_per_min": len(times) / ((end - first) / 60), "median_call_s": statistics.median(times),
            "wall_s": end - first, "overlap_start_s": start - first}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--jobs", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument("--calls", type=int, default=4, help="timed calls per job")
    parser.add_argument("--compare", action="store_true", help="also run every job with all cores (the old default)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    cores = len(os.sched_getaffinity(0))
    plan = [(k, "share (default)", 0) for k in args.jobs]
    if args.compare:  # one job with all cores is the default already
        plan += [(k, "all cores each", cores) for k in args.jobs if cores // k != cores]
    if not args.json:
        print(f"{cores} cores (other processes share the machine: load average printed per row)")
        print(f"{'jobs':>4} {'threads/job':>11} {'mode':<16} {'calls':>5} {'calls/min':>9} {'median call':>11} "
              f"{'wall':>7} {'load':>5}", flush=True)
    rows = []
    for k, mode, threads in plan:
        r = {"mode": mode, **run_jobs(k, args.calls, threads), "load_average": os.getloadavg()[0]}
        rows.append(r)
        if not args.json:
            print(f"{r['jobs']:>4} {r['threads_per_job']:>11} {r['mode']:<16} {r['calls']:>5} {r['calls_per_min']:>9.1f} "
                  f"{r['median_call_s']:>10.1f}s {r['wall_s']:>6.0f}s {r['load_average']:>5.1f}", flush=True)
    if args.json:
        print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
