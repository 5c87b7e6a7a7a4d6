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
