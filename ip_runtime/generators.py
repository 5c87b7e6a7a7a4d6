"""Problem generators with ISR-LLM's distributions, driven by each domain's ``generator`` spec.

One `random.Random(seed)` draws the whole set in order, so the same (domain, n, count, seed) gives the
same problems on every machine; nothing depends on set or dict iteration order of strings. A case whose
goal already holds, or that repeats an earlier case of the set, is drawn again.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from pathlib import Path

from ip_runtime.domains import (
    Domain,
    PlacementGenerator,
    RecipesGenerator,
    TowersGenerator,
)
from ip_runtime.errors import InputError
from ip_runtime.planner import optimal_plan
from ip_runtime.plans import read_plan
from ip_runtime.sim.model import Atom, GroundAction, ProblemModel, Task, atom

__all__ = ["Problem", "generate", "write_problem_set", "read_problem_set"]

MAX_DRAWS = 10_000


@dataclass(frozen=True)
class Problem:
    """One generated case: its PDDL, task text and optimal reference plan."""

    problem_id: str  # "p01"
    n: int
    init: tuple[Atom, ...]
    goal_pos: tuple[Atom, ...]
    goal_neg: tuple[Atom, ...]
    pddl: str
    text: str
    plan: tuple[str, ...]

    def task(self, domain: Domain) -> Task:
        return domain.task(ProblemModel.parse(self.pddl, source=f"{self.problem_id}.pddl"))


# --------------------------------------------------------------------------------------------- drawing
def _towers(g: TowersGenerator, objs: dict[str, list[str]], rng: random.Random):
    blocks = list(objs[g.type])
    n = len(blocks)
    order = blocks[:]
    rng.shuffle(order)
    # layered start: layer 0 has 1..n blocks on the table; each further layer 1..min(previous, remaining)
    layers: list[list[str]] = []
    i = 0
    prev = n
    while i < n:
        k = rng.randint(1, min(prev, n - i))
        layers.append(order[i : i + k])
        i += k
        prev = k
    init: list[Atom] = []
    on_top: dict[str, str] = {}
    for b in layers[0]:
        init.append(atom(g.on_table, b))
    for below, layer in zip(layers, layers[1:]):
        supports = rng.sample(below, len(layer))
        for b, s in zip(layer, supports):
            init.append(atom(g.on, b, s))
            on_top[s] = b
    for b in order:
        if b not in on_top:
            init.append(atom(g.clear, b))
    tower = blocks[:]
    rng.shuffle(tower)  # tower[0] on top ... tower[-1] on the table
    # written bottom-up: the external validator reports the first unsatisfied goal atom in this order,
    # which is ISR-LLM's bottom-up scan of the tower
    pairs = list(zip(tower, tower[1:]))[::-1]
    goal = [atom(g.on_table, tower[-1])] + [atom(g.on, a, b) for a, b in pairs]
    return init, goal, []


def _placement(g: PlacementGenerator, objs: dict[str, list[str]], rng: random.Random):
    locs = objs[g.location_type]
    init: list[Atom] = []
    for agent, pred in g.agents.items():
        init.append(atom(pred, agent, rng.choice(locs)))
    goal: list[Atom] = []
    starts = {b: rng.choice(locs) for b in objs[g.item_type]}
    for b, r in starts.items():
        init.append(atom(g.item_predicate, b, r))
    for b in objs[g.item_type]:
        goal.append(atom(g.item_predicate, b, rng.choice(locs)))
    return init, goal, []


def _recipes(g: RecipesGenerator, objs: dict[str, list[str]], rng: random.Random):
    items = objs[g.item_type]
    goal: list[Atom] = []
    neg: list[Atom] = []
    for c in objs[g.container_type]:
        k = rng.randint(g.min_items, min(g.max_items, len(items)))
        chosen = sorted(rng.sample(items, k), key=items.index)
        goal += [atom(g.predicate, c, i) for i in chosen]
        if g.exact:
            neg += [atom(g.predicate, c, i) for i in items if i not in chosen]
    return [], goal, neg


_DRAW = {"towers": _towers, "placement": _placement, "recipes": _recipes}


def generate(domain: Domain, n: int, count: int, seed: int) -> list[Problem]:
    """`count` distinct non-trivial problems of size `n`, each with an optimal reference plan."""
    if n < 1:
        raise InputError(f"n: must be at least 1, got {n}")
    if count < 1:
        raise InputError(f"count: must be at least 1, got {count}")
    rng = random.Random(f"{domain.name}/{n}/{seed}")
    objs = domain.object_names(n)
    gen = domain.spec.generator
    static = domain.init_atoms()
    seen: set[tuple[frozenset[str], frozenset[str], frozenset[str]]] = set()
    out: list[Problem] = []
    draws = 0
    width = max(2, len(str(count)))
    while len(out) < count:
        draws += 1
        if draws > MAX_DRAWS:
            raise InputError(
                f"count: only {len(out)} distinct non-trivial problems found for {domain.name} n={n} "
                f"after {MAX_DRAWS} draws, asked for {count}"
            )
        init, goal, neg = _DRAW[gen.kind](gen, objs, rng)
        init = static + init
        key = (frozenset(init), frozenset(goal), frozenset(neg))
        state = frozenset(init)
        if key in seen or (set(goal) <= state and not set(neg) & state):
            continue
        seen.add(key)
        pid = f"p{len(out) + 1:0{width}d}"
        pddl = domain.problem_pddl(f"{domain.name}-n{n}-{pid}", n, init, goal, neg)
        task = domain.task(ProblemModel.parse(pddl, source=f"{pid}.pddl"))
        plan = optimal_plan(task)
        out.append(
            Problem(
                problem_id=pid,
                n=n,
                init=tuple(init),
                goal_pos=tuple(goal),
                goal_neg=tuple(neg),
                pddl=pddl,
                text=domain.task_text(n, init, goal),
                plan=tuple(str(a) for a in plan),
            )
        )
    return out


def plan_text(plan: list[str] | tuple[str, ...] | list[GroundAction]) -> str:
    return "".join(f"{a}\n" for a in plan)


def write_problem_set(domain: Domain, problems: list[Problem], out: str | Path) -> Path:
    """Write ``domain.pddl`` and per problem ``pNN.pddl``, ``pNN.txt``, ``pNN.plan`` into `out`.

    Files are written to a temporary name and renamed, so an interrupted write leaves no half file.
    """
    d = Path(out)
    d.mkdir(parents=True, exist_ok=True)
    _write(d / "domain.pddl", domain.pddl_path.read_text(encoding="utf-8"))
    for p in problems:
        _write(d / f"{p.problem_id}.pddl", p.pddl)
        _write(d / f"{p.problem_id}.txt", p.text + "\n")
        _write(d / f"{p.problem_id}.plan", plan_text(p.plan))
    return d


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def read_problem_set(domain: Domain, folder: str | Path) -> list[Problem]:
    """Load a problem set written by `write_problem_set` (or by hand: pNN.pddl with optional .txt/.plan)."""
    d = Path(folder)
    if not d.is_dir():
        raise InputError("problem set folder not found", source=str(d))
    out = []
    for pf in sorted(d.glob("p*.pddl")):
        pm = ProblemModel.load(pf)
        task = domain.task(pm)
        txt = pf.with_suffix(".txt")
        plan = pf.with_suffix(".plan")
        init = tuple(sorted(pm.init))
        n = _size_of(domain, pm)
        text = (
            txt.read_text(encoding="utf-8").strip()
            if txt.exists()
            else domain.task_text(n, list(init), list(pm.goal_pos))
        )
        if plan.exists():
            steps = tuple(str(a) for a in read_plan(task, plan))
        else:
            steps = tuple(str(a) for a in optimal_plan(task))
        out.append(Problem(pf.stem, n, init, pm.goal_pos, pm.goal_neg, pf.read_text(encoding="utf-8"), text, steps))
    if not out:
        raise InputError("no problem files (p*.pddl) in the folder", source=str(d))
    return out


def _size_of(domain: Domain, pm: ProblemModel) -> int:
    for typ, o in domain.spec.objects.items():
        if o.count == "n":
            return sum(1 for t in pm.objects.values() if t == typ)
    return 0
