"""The compiled fast path: every ground action as four integer bit masks over the task's atoms.

A state is a Python int with one bit per atom. Applicability is ``s & pre == pre and not s & neg``;
application is ``(s & ~delete) | add`` (delete before add, as in `model`). Used by the reference planner
and by anything that applies many actions; `model.Task` stays the readable, checked reference.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

from ip_runtime.sim.model import Atom, GroundAction, State, Task

__all__ = ["CompiledAction", "CompiledTask"]


@dataclass(frozen=True, slots=True)
class CompiledAction:
    index: int
    pre: int
    neg: int
    add: int
    keep: int  # ~delete, limited to the task's atoms
    action: GroundAction

    def applicable(self, s: int) -> bool:
        return s & self.pre == self.pre and not s & self.neg

    def apply(self, s: int) -> int:
        return (s & self.keep) | self.add


class CompiledTask:
    """Bit-mask form of a `Task`. Atoms outside the task's ground atoms cannot be encoded."""

    def __init__(self, task: Task) -> None:
        self.task = task
        atoms: set[Atom] = set(task.init) | set(task.goal_pos) | set(task.goal_neg)
        for ga in task.ground_actions:
            atoms |= ga.pre_pos | ga.pre_neg | ga.add | ga.delete
        self.atoms: tuple[Atom, ...] = tuple(sorted(atoms))
        self.bit = {a: 1 << i for i, a in enumerate(self.atoms)}
        full = (1 << len(self.atoms)) - 1
        self.actions: tuple[CompiledAction, ...] = tuple(
            CompiledAction(
                i,
                self.mask(ga.pre_pos),
                self.mask(ga.pre_neg),
                self.mask(ga.add),
                full & ~self.mask(ga.delete),
                ga,
            )
            for i, ga in enumerate(task.ground_actions)
        )
        self.by_text = {str(ca.action): ca for ca in self.actions}
        self.init = self.mask(task.init)
        self.goal_pos = self.mask(task.goal_pos)
        self.goal_neg = self.mask(task.goal_neg)

    def mask(self, atoms: Iterable[Atom]) -> int:
        m = 0
        for a in atoms:
            m |= self.bit[a]
        return m

    def encode(self, state: State) -> int:
        return self.mask(state)

    def decode(self, s: int) -> State:
        return frozenset(a for i, a in enumerate(self.atoms) if s >> i & 1)

    def is_goal(self, s: int) -> bool:
        return s & self.goal_pos == self.goal_pos and not s & self.goal_neg

    def successors(self, s: int):
        for ca in self.actions:
            if s & ca.pre == ca.pre and not s & ca.neg:
                yield ca, (s & ca.keep) | ca.add


def estimate_plan_length(task: Task) -> int:
    """The length of a relaxed plan (delete effects ignored, FF-style extraction): a quick estimate of how
    long a plan for the task is, to size step budgets when no reference plan is known. 0 if the goal
    holds; the number of positive goal atoms if the relaxation cannot reach them."""
    ct = CompiledTask(task)
    goal = ct.goal_pos & ~ct.init
    if not goal and not ct.init & ct.goal_neg:
        return 0
    reached, layer_of = ct.init, {}
    layers: list[list[CompiledAction]] = []
    while reached & ct.goal_pos != ct.goal_pos:
        new_acts = [ca for ca in ct.actions if reached & ca.pre == ca.pre and ca.add & ~reached]
        if not new_acts:
            return max(1, bin(goal).count("1"))
        nxt = reached
        for ca in new_acts:
            nxt |= ca.add
        layers.append(new_acts)
        for i in range(len(ct.atoms)):
            bit = 1 << i
            if nxt & bit and not reached & bit:
                layer_of[bit] = len(layers)
        reached = nxt
    # backward: for every open goal atom, one achiever from the layer that first reached it
    chosen: set[int] = set()
    open_atoms = [1 << i for i in range(len(ct.atoms)) if goal >> i & 1]
    seen = set(open_atoms)
    while open_atoms:
        bit = open_atoms.pop()
        k = layer_of.get(bit, 0)
        if k == 0:
            continue
        ca = next(a for a in layers[k - 1] if a.add & bit)
        if ca.index in chosen:
            continue
        chosen.add(ca.index)
        for i in range(len(ct.atoms)):
            b = 1 << i
            if ca.pre & b and b not in seen and not ct.init & b:
                seen.add(b)
                open_atoms.append(b)
    return max(1, len(chosen))
