"""Problem generators: determinism, ISR-LLM's distributions, reference plans valid and optimal."""

from __future__ import annotations

import os
import subprocess
import sys
from collections import deque
from pathlib import Path

import pytest
from sim_helpers import DOMAINS, up_problem, up_verdict

from ip_runtime.domains import load_domain
from ip_runtime.validation.external import validate_plan
from ip_runtime.planning.generators import generate, read_problem_set, write_problem_set
from ip_runtime.sim.plans import parse_plan
from ip_runtime.sim.model import State, Task, parse_atom

REPO = Path(__file__).resolve().parent.parent

_WRITE_SETS = """
import sys
from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate, write_problem_set
out = sys.argv[1]
for name, n in [("blocksworld", 4), ("ballmoving", 3), ("cooking", 3)]:
    d = load_domain(name)
    write_problem_set(d, generate(d, n, 6, seed=11), f"{out}/{name}")
"""


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_byte_identical_across_processes_and_hash_seeds(tmp_path):
    trees = []
    for hashseed in ("0", "12345"):
        out = tmp_path / f"h{hashseed}"
        env = {**os.environ, "PYTHONHASHSEED": hashseed, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
        subprocess.run([sys.executable, "-c", _WRITE_SETS, str(out)], check=True, env=env, cwd=REPO, timeout=600)
        trees.append(_tree(out))
    assert trees[0] == trees[1]
    assert len(trees[0]) == 3 * (1 + 6 * 3)


def test_seed_changes_the_set():
    d = load_domain("ballmoving")
    assert [p.pddl for p in generate(d, 3, 5, 0)] != [p.pddl for p in generate(d, 3, 5, 1)]
    assert [p.pddl for p in generate(d, 3, 5, 0)] == [p.pddl for p in generate(d, 3, 5, 0)]


@pytest.mark.parametrize("name", DOMAINS)
def test_no_duplicates_and_no_trivial_problems(name):
    d = load_domain(name)
    problems = generate(d, 3, 40, seed=5)
    keys = {(frozenset(p.init), p.goal_pos, p.goal_neg) for p in problems}
    assert len(keys) == len(problems)
    for p in problems:
        task = p.task(d)
        assert not task.is_goal(task.init)
        assert p.plan


def test_blocksworld_goal_is_always_one_full_tower():
    d = load_domain("blocksworld")
    for n in (3, 4, 5):
        for p in generate(d, n, 25, seed=n):
            blocks = {f"b{i}" for i in range(1, n + 1)}
            on = dict(parse_atom(a)[1] for a in p.goal_pos if a.startswith("(on "))
            base = [parse_atom(a)[1][0] for a in p.goal_pos if a.startswith("(on-table ")]
            assert len(base) == 1 and len(on) == n - 1 and not p.goal_neg
            # walk down from the unique top: every block exactly once, ending at the base
            top = (blocks - set(on.values())).pop()
            seen = [top]
            while seen[-1] in on:
                seen.append(on[seen[-1]])
            assert set(seen) == blocks and seen[-1] == base[0]


def test_ballmoving_about_a_quarter_of_balls_start_at_their_goal():
    d = load_domain("ballmoving")
    at_goal = total = 0
    for p in generate(d, 3, 300, seed=2):
        start = {parse_atom(a)[1][0]: parse_atom(a)[1][1] for a in p.init if a.startswith("(at ")}
        goal = {parse_atom(a)[1][0]: parse_atom(a)[1][1] for a in p.goal_pos}
        assert set(start) == set(goal) == {"ball1", "ball2", "ball3"}
        at_goal += sum(start[b] == goal[b] for b in goal)
        total += len(goal)
    # 1/4 per ball, slightly less after rejecting "all at goal": (1/4 - 1/64) / (1 - 1/64) = 0.238
    assert 0.19 < at_goal / total < 0.29


@pytest.mark.parametrize("n, lo, hi, mean_", [(3, 6, 12, 9), (4, 8, 16, 12)])
def test_cooking_recipes(n, lo, hi, mean_):
    d = load_domain("cooking")
    problems = generate(d, n, 80, seed=4)
    adds = []
    for p in problems:
        per_pot: dict[str, set[str]] = {}
        for a in p.goal_pos:
            pot, ing = parse_atom(a)[1]
            per_pot.setdefault(pot, set()).add(ing)
        assert sorted(per_pot) == [f"pot{i}" for i in range(1, n + 1)]
        assert all(2 <= len(v) <= 4 for v in per_pot.values())
        # exact match: every other (pot, ingredient) pair is forbidden
        assert len(p.goal_pos) + len(p.goal_neg) == 6 * n
        assert p.init == ("(arm-empty)",)
        adds.append(len(p.goal_pos))
    assert lo <= min(adds) and max(adds) <= hi
    assert abs(sum(adds) / len(adds) - mean_) < 0.6


@pytest.mark.parametrize("name", DOMAINS)
def test_reference_plans_accepted_by_unified_planning_and_our_validator(name):
    d = load_domain(name)
    for p in generate(d, 3, 4, seed=9):
        task = p.task(d)
        result = validate_plan(d, task, parse_plan(task, "\n".join(p.plan)))
        assert result.valid and result.feedback == ""
        assert up_verdict(up_problem(d, p.pddl), p.plan) == (True, None)


def test_problem_set_round_trip(tmp_path):
    d = load_domain("cooking")
    problems = generate(d, 3, 3, seed=1)
    write_problem_set(d, problems, tmp_path)
    back = read_problem_set(d, tmp_path)
    assert [(p.problem_id, p.plan, p.text) for p in back] == [(p.problem_id, p.plan, p.text) for p in problems]


# -------------------------------------------------------------------------------------------- optimality
def _bfs_length(task: Task, prune=lambda s: False) -> int:
    """Shortest plan length by breadth-first search over `model.Task` (independent of the A* planner)."""
    if task.is_goal(task.init):
        return 0
    seen: set[State] = {task.init}
    frontier = deque([(task.init, 0)])
    while frontier:
        s, g = frontier.popleft()
        for _, t in task.successors(s):
            if t in seen or prune(t):
                continue
            if task.is_goal(t):
                return g + 1
            seen.add(t)
            frontier.append((t, g + 1))
    raise AssertionError("no plan")


@pytest.mark.parametrize("name, n, count", [("blocksworld", 3, 6), ("blocksworld", 4, 2), ("ballmoving", 2, 5),
                                            ("ballmoving", 3, 2), ("cooking", 1, 4), ("cooking", 2, 2)])
def test_reference_plans_are_optimal(name, n, count):
    d = load_domain(name)
    for p in generate(d, n, count, seed=13):
        task = p.task(d)
        forbidden = task.goal_neg
        # cooking: (contain ...) is never deleted, so a state holding a forbidden one is a dead end
        prune = (lambda s: bool(s & forbidden)) if name == "cooking" else (lambda s: False)
        assert len(p.plan) == _bfs_length(task, prune), p.problem_id
