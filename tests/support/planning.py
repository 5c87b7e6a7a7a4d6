"""unified-planning's environment, set up once for every test that asks it for a second opinion (`up_env`, also the
conftest's fixture), and `_plans`, the plans to judge against it: a task's reference plan, random plans and walks, and
mutations of the reference (for ip-validate's and ip-verify's corpora)."""

from __future__ import annotations

import functools
import random
from typing import Any

__all__ = ["up_env"]


@functools.cache
def up_env() -> Any:
    """unified-planning's global environment, quiet and as permissive about names as PDDL is.

    ``credits_stream = None``: no credits banner on every engine call. ``error_used_name = False``: an action
    and a predicate may share a name, as PDDL allows (tyreworld's ``open``)."""
    from unified_planning.shortcuts import get_environment

    env = get_environment()
    env.credits_stream = None
    env.error_used_name = False
    return env


# ------------------------------------------------------------------------------ agreement with unified-planning
def _plans(task, reference: list[str], rng: random.Random) -> list[list[str]]:
    """The reference plan, random plans, random walks with a random tail, and mutations of the reference."""
    acts = [str(a) for a in task.ground_actions]
    plans = [reference, []]
    for _ in range(6):
        plans.append([rng.choice(acts) for _ in range(rng.randint(1, 10))])
    for _ in range(6):
        s, walk = task.init, []
        for _ in range(rng.randint(1, 12)):
            ga, s = rng.choice(list(task.successors(s)))
            walk.append(str(ga))
        plans.append(walk + [rng.choice(acts) for _ in range(rng.randint(0, 3))])
    positions = sorted(rng.sample(range(len(reference)), min(8, len(reference))))
    for i in positions:
        plans.append(reference[:i] + reference[i + 1 :])  # delete a step
        if i + 1 < len(reference):
            p = list(reference)
            p[i], p[i + 1] = p[i + 1], p[i]  # swap neighbours
            plans.append(p)
        p = list(reference)
        p[i] = rng.choice(acts)  # replace a step
        plans.append(p)
        if len(reference) > 1:
            q = list(reference)
            j = rng.choice([k for k in range(len(q)) if k != i])
            q[i], q[j] = q[j], q[i]  # swap any two
            plans.append(q)
    plans.append(reference + [reference[-1]])  # repeat the last step after the goal
    return plans
