"""Time from the start of a run to its first model call, on problem folders (LLM+P's published domains).

    .venv/bin/python benchmarks/bench_first_call.py [FOLDER ...] [--method inverse_prompt] [--profile N]

Each folder is run as `ip-run domain.path=FOLDER problems=FOLDER method=...` would run it (same config, same
code path) in a fresh process, with a scripted model that stops the run at its first call; the figure is
the seconds from the process start (imports included) to that call, and where the time went: reference
plans, loading the domain and problems, the inverse-map check, demos. `--profile N` prints the N most
expensive functions (cProfile, cumulative). Default folders: tests/data/llmpddl/*. The goal:
within 30 s for barman.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import cProfile, json, os, pstats, sys, time
T0 = float(sys.argv[1])
folder, method, run_dir, top = sys.argv[2], sys.argv[3], sys.argv[4], int(sys.argv[5])
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
sys.path.insert(0, os.path.join(os.getcwd(), "tests"))
import logging
logging.disable(logging.WARNING)
from hydra import compose, initialize_config_dir
from ip_runtime.cli.run import CONF_DIR
from ip_runtime.run import job as runner
from ip_runtime.planning import generators
from ip_runtime.sim import checks
import pipelines.demos as demos
from support.scripted import scripted_lm

phases = {}
def timed(mod, name, label):
    fn = getattr(mod, name)
    def wrapper(*a, **k):
        t = time.time()
        try:
            return fn(*a, **k)
        finally:
            phases[label] = phases.get(label, 0.0) + time.time() - t
    setattr(mod, name, wrapper)
timed(runner, "read_problem_set", "problems and reference plans")
timed(generators, "plan_task", "reference planning (summed over parallel planners)")
timed(runner, "require_inverse_map", "inverse-map check")
timed(runner, "load_demos", "demos")

class First(BaseException):
    pass

def answer(step, x):
    raise First(step)

with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
    cfg = compose("config", overrides=[f"domain.path={folder}", f"problems={folder}", f"method={method}",
                                       "progress=false", f"run_dir={run_dir}", "cache=false"])
prof = cProfile.Profile() if top else None
imported = time.time() - T0
if prof: prof.enable()
try:
    runner.run(cfg, lm_factory=lambda w: scripted_lm(answer, w)[0])
    step = None
except First as exc:
    step = str(exc)
first = time.time() - T0
if prof:
    prof.disable()
    pstats.Stats(prof, stream=sys.stderr).sort_stats("cumulative").print_stats(top)
print(json.dumps({"first_call_s": round(first, 2), "step": step, "imports_s": round(imported, 2),
                  "phases": {k: round(v, 2) for k, v in phases.items()}}))
"""


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="*", type=Path)
    ap.add_argument("--method", default="inverse_prompt")
    ap.add_argument("--profile", type=int, default=0, metavar="N")
    args = ap.parse_args()
    folders = args.folders or sorted(p for p in (ROOT / "tests" / "data" / "llmpddl").iterdir() if p.is_dir())
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}; method={args.method}")
    print(f"{'folder':<28} {'first call':>10} {'imports':>8}  phases (s)")
    import tempfile

    for folder in folders:
        with tempfile.TemporaryDirectory(prefix="bench-first-") as run_dir:
            t0 = time.time()
            out = subprocess.run([sys.executable, "-c", CHILD, repr(t0), str(folder.resolve()), args.method, run_dir,
                                  str(args.profile)], cwd=ROOT, capture_output=True, text=True, timeout=1800,
                                 env={**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"})
        if out.returncode != 0:
            print(f"{folder.name:<28} failed: {(out.stderr.strip().splitlines() or ['?'])[-1][:200]}")
            continue
        if args.profile:
            print(out.stderr)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        order = ["problems and reference plans", "reference planning (summed over parallel planners)", "inverse-map check", "demos"]
        phases = ", ".join(f"{k} {r['phases'][k]}" for k in order if k in r["phases"])
        print(f"{folder.name:<28} {r['first_call_s']:>9.1f}s {r['imports_s']:>7.1f}s  {phases}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
