"""Checked applications per second: compiled bit masks vs `model.Task` vs unified-planning.

Usage: ``python benchmarks/bench_sim.py [--n 4] [--steps 1000000] [--up-steps 5000] [--seed 0]``

The work is one seeded random walk on an ``--n``-block blocksworld problem: at each step a ground action
is drawn uniformly (including inapplicable ones), its applicability is checked, and it is applied if it
applies. Every check (+ apply) counts as one checked application. All three implementations follow the
same draws, so they walk through the same states; the script checks they end in the same state.
unified-planning's SequentialSimulator is much slower, so it runs the first ``--up-steps`` draws only.
Target: compiled >= 200,000 applications/s and >= 20x unified-planning.

Uniform draws over all ground actions mostly hit inapplicable ones (a cheap failed check), so the script
also times a second walk in which every draw is applicable (each step a check and an apply).
"""

from __future__ import annotations

import argparse
import os
import random
import sys
import time

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=4, help="number of blocks")
    ap.add_argument("--steps", type=int, default=1_000_000, help="draws for the compiled path")
    ap.add_argument("--model-steps", type=int, default=200_000, help="draws for the model.Task path")
    ap.add_argument("--up-steps", type=int, default=5_000, help="draws for unified-planning")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from ip_runtime.domains import load_domain
    from ip_runtime.sim.compiled import CompiledTask
    from ip_runtime.sim.model import ProblemModel

    domain = load_domain("blocksworld")
    blocks = [f"b{i}" for i in range(1, args.n + 1)]
    init = ["(arm-empty)"] + [f"(on-table {b})" for b in blocks] + [f"(clear {b})" for b in blocks]
    goal = [f"(on {a} {b})" for a, b in zip(blocks, blocks[1:])] + [f"(on-table {blocks[-1]})"]
    problem_text = domain.problem_pddl("bench", args.n, init, goal)
    task = domain.task(ProblemModel.parse(problem_text, source="bench.pddl"))
    ct = CompiledTask(task)
    actions = task.ground_actions
    rng = random.Random(args.seed)
    total = max(args.steps, args.model_steps, args.up_steps)
    draws = [rng.randrange(len(actions)) for _ in range(total)]
    print(f"blocksworld n={args.n}: {len(actions)} ground actions, {len(ct.atoms)} atoms, seed {args.seed}")

    mixed = draws
    cacts = ct.actions
    # a second workload where every draw applies: a random walk over applicable actions only
    rng2 = random.Random(args.seed)
    s = ct.init
    applying = []
    for _ in range(total):
        options = [ca.index for ca in cacts if s & ca.pre == ca.pre and not s & ca.neg]
        j = options[rng2.randrange(len(options))]
        applying.append(j)
        s = (s & cacts[j].keep) | cacts[j].add
    ok = True
    for label, seq in (("random draws (the target's workload)", mixed), ("applicable draws only", applying)):
        r = _bench_all(task, ct, domain, problem_text, seq, args)
        print(f"-- {label}: {r['applied_fraction']:.0%} of draws apply")
        print(f"compiled (inline masks):   {r['compiled']:12,.0f} checked applications/s")
        print(f"compiled (method calls):   {r['compiled_methods']:12,.0f} checked applications/s")
        print(f"model.Task (frozensets):   {r['model']:12,.0f} checked applications/s")
        print(f"unified-planning 1.3.0:    {r['up']:12,.0f} checked applications/s  ({args.up_steps:,} draws)")
        print(f"ratio compiled / unified-planning: {r['compiled'] / r['up']:,.0f}x   "
              f"(model.Task / unified-planning: {r['model'] / r['up']:,.0f}x)")
        ok = ok and r["compiled"] >= 200_000 and r["compiled"] / r["up"] >= 20
    print(f"target (>= 200,000/s and >= 20x unified-planning): {'met' if ok else 'NOT met'}")
    return 0 if ok else 1


def _bench_all(task, ct, domain, problem_text, draws, args) -> dict[str, float]:
    cacts = ct.actions
    actions = task.ground_actions
    walk = draws[: args.steps]
    # compiled: the loop the planner runs, masks read from the compiled actions
    t0 = time.perf_counter()
    s = ct.init
    applied = 0
    for i in walk:
        ca = cacts[i]
        if s & ca.pre == ca.pre and not s & ca.neg:
            s = (s & ca.keep) | ca.add
            applied += 1
    rate_c = len(walk) / (time.perf_counter() - t0)
    # compiled through the CompiledAction methods
    t0 = time.perf_counter()
    s = ct.init
    for i in walk:
        ca = cacts[i]
        if ca.applicable(s):
            s = ca.apply(s)
    rate_cm = len(walk) / (time.perf_counter() - t0)
    # readable model: frozensets
    walk_m = draws[: args.model_steps]
    t0 = time.perf_counter()
    st = task.init
    for i in walk_m:
        ga = actions[i]
        if ga.applicable(st):
            st = ga.apply(st)
    rate_m = len(walk_m) / (time.perf_counter() - t0)
    if ct.decode(_replay(ct, walk_m)) != st:
        raise SystemExit("model.Task path diverged from the compiled path")
    rate_up = _bench_up(domain, problem_text, task, ct, draws[: args.up_steps])
    return {"compiled": rate_c, "compiled_methods": rate_cm, "model": rate_m, "up": rate_up,
            "applied_fraction": applied / len(walk)}


def _replay(ct, draws) -> int:
    s = ct.init
    for i in draws:
        ca = ct.actions[i]
        if s & ca.pre == ca.pre and not s & ca.neg:
            s = (s & ca.keep) | ca.add
    return s


def _bench_up(domain, problem_text, task, ct, draws) -> float:
    from unified_planning.io import PDDLReader
    from unified_planning.plans import ActionInstance
    from unified_planning.shortcuts import SequentialSimulator, get_environment

    get_environment().credits_stream = None
    problem = PDDLReader().parse_problem_string(domain.pddl_path.read_text(encoding="utf-8"), problem_text)
    instances = [
        ActionInstance(problem.action(ga.name), [problem.object(a) for a in ga.args]) for ga in task.ground_actions
    ]
    with SequentialSimulator(problem, name="sequential_simulator") as sim:
        state = sim.get_initial_state()
        t0 = time.perf_counter()
        for i in draws:
            nxt = sim.apply(state, instances[i])  # None when not applicable
            if nxt is not None:
                state = nxt
        dt = time.perf_counter() - t0
        mine = ct.decode(_replay(ct, draws))
        theirs = set()
        for a in ct.atoms:
            name, *args = a[1:-1].split()
            expr = problem.fluent(name)(*[problem.object(x) for x in args])
            if state.get_value(expr).bool_constant_value():
                theirs.add(a)
    if mine != theirs:
        raise SystemExit("unified-planning's final state differs from the compiled path's")
    return len(draws) / dt


if __name__ == "__main__":
    sys.exit(main())
