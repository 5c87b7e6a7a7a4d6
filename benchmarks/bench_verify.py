"""ip-verify's harness throughput on a benchmark-sized manifest, and its agreement with ip-validate --batch.

    python benchmarks/bench_verify.py [--plans 3000] [--out DIR] [--profile]

Makes a manifest of `--plans` plans (blocksworld n=4..6 from the generator, a quarter of them with renamed
objects and actions and a `names` map, as an obfuscated benchmark ships them; IPC logistics from
tests/data/ipc), valid and broken: reference plans, detours (an action and its inverse inserted), reference plans with a step deleted, swapped, replaced
or repeated, truncated ones, random walks on the simulator with and without a random tail. Then runs

    ip-verify plans=<manifest> method=external_validator     (a process, as a user runs it)
    ip-validate --batch <manifest>

and prints the plans per second of the judging loop (summary.json's `plans_per_s`: reading and checking
the manifest excluded), of the whole command (process start, Hydra, reading the manifest, the viewer page
included) and the share of plans on which ip-verify's `accepted` equals ip-validate's `valid` (must be
100 %), and the simulator's `valid` equals ip-validate's. `--profile` runs the job in-process under cProfile
and prints the top functions.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from ip_runtime.domains import load_domain  # noqa: E402
from ip_runtime.planning.generators import generate, read_problem_set  # noqa: E402

BIN = Path(sys.executable).parent
COLOURS = ["red", "blue", "orange", "yellow", "white", "magenta", "black", "cyan"]
MYSTERY = {"pickup": "attack", "putdown": "succumb", "stack": "overcome", "unstack": "feast"}


def variants(domain, task, reference: list[str], rng: random.Random, k: int) -> list[list[str]]:
    """k plans: the reference, detours (an action and its inverse inserted: still valid), mutations of it,
    truncations, and walks on the simulator."""
    acts = [str(a) for a in task.ground_actions]
    states = list(task.simulate([task.parse_action(a) for a in reference]).states)
    out = [list(reference)]
    while len(out) < k:
        kind = rng.randrange(10)
        p = list(reference)
        i = rng.randrange(len(p)) if p else 0
        if kind >= 7:  # a detour: valid
            succ = list(task.successors(states[i]))
            if succ:
                ga, _ = rng.choice(succ)
                p[i:i] = [str(ga), str(domain.inverse(ga))]
        elif kind == 0 and p:
            del p[i]
        elif kind == 1 and len(p) > 1:
            j = rng.randrange(len(p))
            p[i], p[j] = p[j], p[i]
        elif kind == 2 and p:
            p[i] = rng.choice(acts)
        elif kind == 3:
            p = p[: rng.randrange(len(p) + 1)]
        elif kind == 4 and p:
            p.append(p[-1])
        else:
            s, p = task.init, []
            for _ in range(rng.randint(1, 2 * len(reference) + 2)):
                succ = list(task.successors(s))
                if not succ:
                    break
                ga, s = rng.choice(succ)
                p.append(str(ga))
            if kind == 6:
                p += [rng.choice(acts) for _ in range(rng.randint(1, 3))]
        out.append(p)
    return out


def make_manifest(folder: Path, total: int, seed: int = 0) -> Path:
    rng = random.Random(seed)
    rows: list[dict] = []
    bw = load_domain("blocksworld")
    lg = load_domain(REPO / "tests" / "data" / "ipc" / "logistics")
    lg_problems = read_problem_set(lg, REPO / "tests" / "data" / "ipc" / "logistics")
    n_bw = total * 3 // 5
    per = 20
    sizes = (4, 5, 6)
    count = -(-n_bw // (per * len(sizes)))
    for n in sizes:
        for p in generate(bw, n, count, seed=seed + n):
            prob = folder / f"bw{n}-{p.problem_id}.pddl"
            prob.write_text(p.pddl)
            task = p.task(bw)
            for k, plan in enumerate(variants(bw, task, list(p.plan), rng, per)):
                if len(rows) >= n_bw:
                    break
                row = {"id": f"bw{n}-{p.problem_id}-{k}", "domain": "blocksworld", "problem": prob.name}
                text = "\n".join(plan)
                if rng.random() < 0.25:  # an obfuscated benchmark's names, and the map back
                    objs = {f"b{i}": COLOURS[i - 1] for i in range(1, n + 1)}
                    text = re.sub(r"\((\w+)", lambda m: "(" + MYSTERY[m.group(1)], text)
                    text = re.sub(r"\bb\d+\b", lambda m: objs[m.group(0)], text)
                    row["names"] = {"actions": {b: a for a, b in MYSTERY.items()},
                                    "objects": {b: a for a, b in objs.items()}}
                row["plan_text"] = text
                rows.append(row)
    lg_folder = REPO / "tests" / "data" / "ipc" / "logistics"
    per_lg = -(-(total - len(rows)) // len(lg_problems))
    for p in lg_problems:
        task = p.task(lg)
        for k, plan in enumerate(variants(lg, task, list(p.plan), rng, per_lg)):
            if len(rows) >= total:
                break
            rows.append({"id": f"logistics-{p.problem_id}-{k}", "domain": str(lg_folder / "domain.pddl"),
                         "problem": str(lg_folder / f"{p.problem_id}.pddl") if (lg_folder / f"{p.problem_id}.pddl").exists()
                         else str(next(lg_folder.glob(f"{p.problem_id}.*"))), "plan_text": "\n".join(plan)})
    manifest = folder / "plans.jsonl"
    manifest.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return manifest


def p_cpu(before: os.times_result) -> float:
    """CPU seconds of the child processes since `before` (user + system)."""
    now = os.times()
    return (now.children_user - before.children_user) + (now.children_system - before.children_system)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--plans", type=int, default=3000)
    ap.add_argument("--out", type=Path, default=None, help="working folder (default: a temporary one)")
    ap.add_argument("--profile", action="store_true", help="also profile the job in-process (cProfile)")
    args = ap.parse_args()
    work = args.out or Path(tempfile.mkdtemp(prefix="bench-verify-"))
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    manifest = make_manifest(work, args.plans)
    lines = manifest.read_text().splitlines()
    print(f"manifest: {len(lines)} plans ({sum('names' in ln for ln in lines)} with a name map) in "
          f"{time.perf_counter() - t0:.1f} s: {manifest}")
    env = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
    run_dir = work / "run"
    t0, t_cpu = time.perf_counter(), os.times()
    p = subprocess.run([str(BIN / "ip-verify"), f"plans={manifest}", "method=external_validator",
                        f"hydra.run.dir={run_dir}", "progress=false"], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        print(p.stderr, file=sys.stderr)
        return 1
    summary = json.loads((run_dir / "summary.json").read_text())
    t0 = time.perf_counter()
    b = subprocess.run([str(BIN / "ip-validate"), "--batch", str(manifest)], capture_output=True, text=True, env=env)
    wall_b = time.perf_counter() - t0
    batch = {r["id"]: r for r in map(json.loads, b.stdout.splitlines())}
    recs = {r["id"]: r for r in map(json.loads, (run_dir / "verifications.jsonl").read_text().splitlines())}
    agree = sum(recs[i]["accepted"] == batch[i]["valid"] for i in recs)
    truth = sum(recs[i]["valid"] == batch[i]["valid"] for i in recs)
    valid = sum(bool(r["valid"]) for r in recs.values())
    cpu = p_cpu(t_cpu)
    print(f"ip-verify method=external_validator: {summary['done']} plans ({valid} valid), judging loop "
          f"{summary['judge_s']:.2f} s = {summary['plans_per_s']:,.0f} plans/s wall, "
          f"{summary['done'] / max(1e-9, summary['judge_cpu_s']):,.0f} plans per CPU-second; whole command "
          f"{wall:.2f} s = {summary['done'] / wall:,.0f} plans/s wall, {cpu:.2f} CPU-s = "
          f"{summary['done'] / cpu:,.0f} plans per CPU-second (process start, Hydra, manifest, viewer page included)")
    print(f"ip-validate --batch: {len(batch)} plans in {wall_b:.2f} s")
    print(f"agreement: accepted == ip-validate's valid on {agree}/{len(recs)} = {100 * agree / len(recs):.1f} %; "
          f"simulator's valid == ip-validate's on {truth}/{len(recs)}")
    print(f"load: {os.getloadavg()[0]:.2f} (1-min average, {os.cpu_count()} cores)")
    if args.profile:
        import cProfile
        import pstats

        from hydra import compose, initialize_config_dir

        from ip_runtime.verify import run

        with initialize_config_dir(config_dir=str(REPO / "conf"), version_base=None):
            cfg = compose("verify", overrides=[f"plans={manifest}", "method=external_validator",
                                               f"run_dir={work / 'profile'}", "progress=false"])
        prof = cProfile.Profile()
        prof.enable()
        run(cfg)
        prof.disable()
        pstats.Stats(prof).sort_stats("cumulative").print_stats(25)
    return 0 if agree == len(recs) == truth else 1


if __name__ == "__main__":
    sys.exit(main())
