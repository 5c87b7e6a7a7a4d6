"""Plan validation at benchmark scale: ``ip-validate --batch`` against unified-planning, and one call's CPU.

    LITELLM_LOCAL_MODEL_COST_MAP=True .venv/bin/python benchmarks/bench_validate.py [--per-problem 25]

The set mixes blocksworld with 4, 5 and 6 blocks (generated, seed 0) and the typed IPC logistics domain
shipped with the tests (tests/data/ipc/logistics, more problems drawn by random walks from its problem
files). Each problem gets its reference plan, random walks with a random tail, random plans and
mutations of the reference (dropped, swapped and replaced steps), so valid plans, failing steps and
unmet goals all occur. Printed:

1. plans/s of ``ip-validate --batch MANIFEST`` (one process, wall time including start-up), and of the
   same loop in-process (`ip_runtime.cli.validate.batch`);
2. plans/s of unified-planning's ``PlanValidator`` in-process on the same plans (each problem parsed
   once, each plan parsed from its text), and the ratio; the verdicts are compared plan by plan;
3. CPU seconds (user + system) of a single ``ip-validate DOMAIN PROBLEM PLAN`` call, median of 7;
4. for comparison, plans/s with one ``ip-validate`` process per plan (what a benchmark did before
   batch mode), on 20 plans.

``--baseline REPO`` measures 3 and 4 with another checkout's code (e.g. ``git archive main``), for a
before/after comparison. Bytecode is written for the measured calls (``PYTHONDONTWRITEBYTECODE`` is
unset for them), as in a normal installation.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import random
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
BIN = Path(sys.executable).parent
LOGISTICS = REPO / "tests" / "data" / "ipc" / "logistics"


def _plans(task, reference: list[str], rng: random.Random, k: int) -> list[list[str]]:
    acts = [str(a) for a in task.ground_actions]
    out = [reference]
    while len(out) < k:
        kind = rng.randrange(4)
        if kind == 0:  # a random walk, then a random tail
            s, walk = task.init, []
            for _ in range(rng.randint(1, 12)):
                succ = list(task.successors(s))
                if not succ:
                    break
                ga, s = rng.choice(succ)
                walk.append(str(ga))
            out.append(walk + [rng.choice(acts) for _ in range(rng.randint(0, 2))])
        elif kind == 1:
            out.append([rng.choice(acts) for _ in range(rng.randint(1, 10))])
        elif reference:
            p = list(reference)
            i = rng.randrange(len(p))
            if kind == 2:
                del p[i]
            else:
                p[i] = rng.choice(acts)
            out.append(p)
    return out


def build_set(folder: Path, per_problem: int) -> tuple[list[dict], list[tuple[str, str, list[str]]]]:
    from ip_runtime.domains import load_domain
    from ip_runtime.planning.generators import generate, read_problem_set

    rng = random.Random(0)
    cases: list[tuple[Path, str, list[str]]] = []  # (domain.pddl, problem text, plans)
    items = []
    bw = load_domain("blocksworld")
    for n in (4, 5, 6):
        for p in generate(bw, n, 8, seed=0):
            items.append((bw.pddl_path, p, p.task(bw)))
    # logistics: the shipped problems, and more drawn by random walks from their initial states
    spec = folder / "logistics"
    spec.mkdir()
    (spec / "domain.pddl").write_text((LOGISTICS / "domain.pddl").read_text())
    (spec / "start.pddl").write_text((LOGISTICS / "prob02.pddl").read_text())
    (spec / "domain.yaml").write_text("name: logistics\ngenerator: {kind: random_walk, init_problem: start.pddl, "
                                      "start_walk: 3, min_length: 4, max_length: 10, max_goal: 3}\n")
    lg = load_domain(spec)
    for p in read_problem_set(lg, LOGISTICS) + generate(lg, 2, 21, seed=0):
        items.append((lg.pddl_path, p, p.task(lg)))
    manifest = []
    for k, (dom, p, task) in enumerate(items):
        prob = folder / f"case{k:03d}.pddl"
        prob.write_text(p.pddl)
        for j, plan in enumerate(_plans(task, list(p.plan), rng, per_problem)):
            f = folder / f"case{k:03d}-{j:02d}.plan"
            f.write_text("".join(f"{a}\n" for a in plan))
            manifest.append({"domain": str(dom), "problem": str(prob), "plan": str(f), "id": f"{k}/{j}"})
            cases.append((dom, p.pddl, plan))
    return manifest, cases


def child_cpu(cmd: list[str], **kw) -> tuple[float, subprocess.CompletedProcess]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(cmd, capture_output=True, text=True, **kw)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--per-problem", type=int, default=25)
    ap.add_argument("--baseline", metavar="REPO", help="measure the single call and per-plan processes with this code")
    args = ap.parse_args()
    env = {**os.environ, "PYTHONPATH": str(REPO), "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    code_env = {**env, "PYTHONPATH": str(Path(args.baseline).resolve())} if args.baseline else env
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        manifest, cases = build_set(folder, args.per_problem)
        mf = folder / "manifest.jsonl"
        mf.write_text("".join(json.dumps(m) + "\n" for m in manifest))
        n = len(manifest)
        problems = len({m["problem"] for m in manifest})
        print(f"set: {n} plans over {problems} problems (blocksworld 4-6 blocks, typed logistics)")

        if args.baseline:
            single_and_per_plan(manifest, code_env, f"baseline {args.baseline}")
            return
        # 1. batch mode, one process
        t0 = time.perf_counter()
        cpu, out = child_cpu([str(BIN / "ip-validate"), "--batch", str(mf)], env=env)
        wall = time.perf_counter() - t0
        rows = [json.loads(line) for line in out.stdout.splitlines()]
        assert len(rows) == n and all(r["error"] is None for r in rows), out.stderr
        print(f"ip-validate --batch: {n / wall:,.0f} plans/s wall, {n / cpu:,.0f} plans per CPU second "
              f"({wall:.2f} s wall, {cpu:.2f} s CPU, start-up included); {sum(r['valid'] for r in rows)} valid")
        from ip_runtime.cli.validate import batch

        t0, c0 = time.perf_counter(), time.process_time()
        batch(str(mf), out=io.StringIO(), err=io.StringIO())
        inproc, inproc_cpu = n / (time.perf_counter() - t0), n / (time.process_time() - c0)
        print(f"batch loop in-process: {inproc:,.0f} plans/s wall, {inproc_cpu:,.0f} per CPU second")

        # 2. unified-planning in-process, on the same plans
        from unified_planning.engines import ValidationResultStatus
        from unified_planning.io import PDDLReader
        from unified_planning.shortcuts import PlanValidator, get_environment

        get_environment().credits_stream = None
        reader = PDDLReader()
        parsed: dict[str, object] = {}
        agree = 0
        t0, c0 = time.perf_counter(), time.process_time()
        with PlanValidator(name="sequential_plan_validator") as v:
            for (dom, pddl, plan), row in zip(cases, rows):
                up = parsed.get(pddl)
                if up is None:
                    up = parsed[pddl] = reader.parse_problem_string(Path(dom).read_text(), pddl)
                up_plan = reader.parse_plan_string(up, "".join(f"{a}\n" for a in plan))
                ok = v.validate(up, up_plan).status == ValidationResultStatus.VALID
                agree += ok == row["valid"]
        up_rate, up_cpu = n / (time.perf_counter() - t0), n / (time.process_time() - c0)
        print(f"unified-planning PlanValidator in-process: {up_rate:,.0f} plans/s wall, {up_cpu:,.0f} per CPU second; "
              f"ip-validate --batch is {n / wall / up_rate:.1f}x by wall time, {n / cpu / up_cpu:.1f}x by CPU time "
              f"(in-process loop {inproc_cpu / up_cpu:.1f}x by CPU); verdicts agree on {agree}/{n}")

        single_and_per_plan(manifest, code_env, "this checkout")


def single_and_per_plan(manifest: list[dict], env: dict, label: str) -> None:
    # 3. a single call (one warm-up call writes the bytecode and lark's grammar cache)
    first = manifest[0]
    cmd = [str(BIN / "ip-validate"), first["domain"], first["problem"], first["plan"]]
    subprocess.run(cmd, capture_output=True, env=env)
    cpus = []
    for _ in range(7):
        c, out = child_cpu(cmd, env=env)
        assert out.returncode in (0, 1), out.stderr
        cpus.append(c)
    print(f"[{label}] single ip-validate call: {statistics.median(cpus):.3f} s CPU (median of 7; "
          f"min {min(cpus):.3f})")
    # 4. one process per plan, as before batch mode
    t0 = time.perf_counter()
    for m in manifest[:20]:
        subprocess.run([str(BIN / "ip-validate"), m["domain"], m["problem"], m["plan"]], capture_output=True, env=env)
    print(f"[{label}] one ip-validate process per plan: {20 / (time.perf_counter() - t0):.1f} plans/s")


if __name__ == "__main__":
    main()
