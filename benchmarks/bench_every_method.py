"""Every method on every problem of LLM+P's published domains (tests/data/llmpddl), with a scripted model.

    .venv/bin/python benchmarks/bench_every_method.py [DOMAIN ...]

One `ip-run`-equivalent run per (domain, method) over the domain's whole folder (p01 and p02), through
`ip_runtime.run.job.run` with the scripted model `PlanOracle` of tests/support/scripted.py (the truth for
the translation, each planning step from a plan of the true problem, the validators from the simulator).
Prints, per domain, the wall time and per method "solved/episodes": every method must record one episode per
problem. tests/system/test_every_method_on_foreign_domains.py runs the same on p01 (and LLM+P on both); this
covers both problems of every method.
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("domains", nargs="*", metavar="DOMAIN",
                    help="folders of tests/data/llmpddl (default: all six LLM+P domains)")
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    from support.configs import METHODS, composed
    from support.llmpddl import DATA, LLMPDDL
    from support.scripted import PlanOracle, scripted_lm

    from ip_runtime.domains import load_domain
    from ip_runtime.planning.generators import read_problem_set
    from ip_runtime.records.episode import read_jsonl
    from ip_runtime.run.job import run

    names = args.domains or LLMPDDL
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    root = Path(tempfile.mkdtemp(prefix="bench-every-method-"))
    total = missing = 0
    try:
        for name in names:
            folder = DATA / name
            d = load_domain(folder)
            problems = read_problem_set(d, folder)
            t0, row = time.time(), []
            for method in METHODS:
                run_dir = root / f"{name}-{method}"
                cfg = composed([f"domain.path={folder}", f"problems={folder}", f"method={method}", "progress=false",
                                f"run_dir={run_dir}", "cache=false"])
                run(cfg, lm_factory=lambda w: scripted_lm(PlanOracle(d, problems), w)[0])
                recs = list(read_jsonl(run_dir / "episodes.jsonl"))
                ids = [r["problem_id"] for r in recs]
                missing += len({p.problem_id for p in problems} - set(ids))
                total += len(recs)
                row.append(f"{method} {sum(r['success'] for r in recs)}/{len(recs)}")
            print(f"{name}: {time.time() - t0:.0f} s; " + ", ".join(row), flush=True)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(f"{total} episodes recorded, {missing} problem(s) without one")
    return 1 if missing else 0


if __name__ == "__main__":
    sys.exit(main())
