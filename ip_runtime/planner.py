"""Optimal reference plans: A* over the compiled task.

The heuristic counts unsatisfied goal literals divided by the most goal literals one action can fix,
which never overestimates. Two safe prunings keep search small: an action that makes a forbidden goal
atom true that no action can delete again is never taken, and a state holding such an atom is dead.
Ties break on insertion order, so the plan is the same on every machine and for every PYTHONHASHSEED.
"""

from __future__ import annotations

import heapq
import math

from ip_runtime.errors import IPError
from ip_runtime.sim.compiled import CompiledTask
from ip_runtime.sim.model import GroundAction, Task

__all__ = ["PlanningError", "optimal_plan"]


class PlanningError(IPError):
    pass


def optimal_plan(task: Task, max_expansions: int = 2_000_000) -> list[GroundAction]:
    """A shortest plan from the task's initial state to its goal; PlanningError when none exists."""
    ct = CompiledTask(task)
    simple = ct.simple  # STRIPS only: the masks say everything (else: conditional effects, derived atoms)
    deletable = 0
    for ca in ct.actions:
        deletable |= ca.del_any
    # derived atoms change without being deleted: the prunings and h^max below assume they do not
    permanent_forbidden = ct.goal_neg & ~deletable if ct.derive is None else 0
    actions = [ca for ca in ct.actions if not (ca.add_any & permanent_forbidden)]
    fix = 1
    for ca in actions:
        fixed = bin(ca.add_any & ct.goal_pos).count("1") + bin(ca.del_any & ct.goal_neg).count("1")
        fix = max(fix, fixed)
    if ct.derive is not None:
        fix = max(fix, len(ct.atoms))  # one action may change any number of derived goal atoms
    gpos, gneg = ct.goal_pos, ct.goal_neg
    gtest = ct.goal_test
    relaxed = _Relaxation(ct, actions)
    use_hmax = ct.derive is None

    def h(s: int) -> float:
        if s & permanent_forbidden:
            return math.inf
        unsat = bin(gpos & ~s).count("1") + bin(gneg & s).count("1")
        hc = math.ceil(unsat / fix)
        return max(hc, relaxed.hmax(s)) if use_hmax else hc

    start = ct.init
    h0 = h(start)
    if h0 == math.inf:
        raise PlanningError(f"{task.problem.name}: the goal is unreachable")
    parent: dict[int, tuple[int, int] | None] = {start: None}
    g_of = {start: 0}
    counter = 0
    heap = [(h0, h0, counter, start)]
    expansions = 0
    while heap:
        f, hs, _, s = heapq.heappop(heap)
        g = g_of[s]
        if f > g + hs:  # stale entry
            continue
        if s & gpos == gpos and not s & gneg and (gtest is None or gtest(s)):
            return _extract(ct, parent, s)
        expansions += 1
        if expansions > max_expansions:
            raise PlanningError(f"{task.problem.name}: search exceeded {max_expansions} expansions")
        for ca in actions:
            if s & ca.pre == ca.pre and not s & ca.neg and (simple or ca.test is None or ca.test(s)):
                t = (s & ca.keep) | ca.add if simple else ca.apply(s)
                gt = g + 1
                if gt < g_of.get(t, math.inf):
                    ht = h(t)
                    if ht == math.inf:
                        continue
                    g_of[t] = gt
                    parent[t] = (s, ca.index)
                    counter += 1
                    heapq.heappush(heap, (gt + ht, ht, counter, t))
    raise PlanningError(f"{task.problem.name}: no plan exists")


class _Relaxation:
    """Delete relaxation with negative preconditions compiled into complement facts ("X is false").

    A complement fact is made true only by an action that deletes X, so an irreversible effect (cooking's
    ``picked``) stays irreversible and dead ends are seen. `hmax` is the h^max value: the number of
    relaxed layers until every positive goal atom is reached (inf if never), which is admissible.
    """

    def __init__(self, ct: CompiledTask, actions) -> None:
        n = len(ct.atoms)
        negs = 0
        for ca in actions:
            negs |= ca.neg
        self.n = n
        self.comp_atoms = [i for i in range(n) if negs >> i & 1]
        self.acts = []
        for ca in actions:
            pre = ca.pre  # general preconditions and effect conditions relaxed away: admissible
            add = ca.add_any
            dele = ca.del_any
            for j, i in enumerate(self.comp_atoms):
                if ca.neg >> i & 1:
                    pre |= 1 << (n + j)
                if dele >> i & 1:
                    add |= 1 << (n + j)
            self.acts.append((pre, add))
        self.goal = ct.goal_pos

    def hmax(self, s: int) -> float:
        r = s
        for j, i in enumerate(self.comp_atoms):
            if not s >> i & 1:
                r |= 1 << (self.n + j)
        layer = 0
        goal = self.goal
        while r & goal != goal:
            new = r
            for pre, add in self.acts:
                if r & pre == pre:
                    new |= add
            if new == r:
                return math.inf
            r = new
            layer += 1
        return layer


def _extract(ct: CompiledTask, parent: dict, s: int) -> list[GroundAction]:
    out = []
    while parent[s] is not None:
        prev, idx = parent[s]
        out.append(ct.actions[idx].action)
        s = prev
    return out[::-1]
