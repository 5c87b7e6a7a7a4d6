"""Property checks over sampled states: the inverse-action map of a domain.

The inverse-prompt validator undoes each planned step with the domain's inverse action and compares the
states; that is sound only if, for every action that changes the state, applying its inverse right
after it is possible and restores the state exactly. `check_inverse_map` tests this on given states;
`sample_states` draws reachable states by seeded random walks.
"""

from __future__ import annotations

import random
from typing import Iterable, Iterator

from ip_runtime.errors import InputError
from ip_runtime.sim.model import GroundAction, State, Task, diff_states, format_state

__all__ = ["check_inverse_map", "require_inverse_map", "sample_states"]


def check_inverse_map(domain, task: Task, states: Iterable[State]) -> list[str]:
    """Violations of the inverse map (empty if it holds) over ``states``.

    For every ground action applicable in a state whose add effects are not all already true there
    (an action that adds nothing new, such as a second identical ``add``, has nothing to undo), the
    inverse must apply in the successor and lead back to exactly the same state.
    """
    return [message for _, message in _violations(domain, task, states)]


def _violations(domain, task: Task, states: Iterable[State]) -> Iterator[tuple[GroundAction, str]]:
    for state in states:
        for ga in task.ground_actions:
            if not ga.applicable(state) or ga.add <= state:
                continue
            inv = domain.inverse(ga)
            after = ga.apply(state)
            bad = inv.unsatisfied(after)
            if bad:
                yield ga, (
                    f"{ga} then {inv}: the inverse is not applicable ({', '.join(bad)} unsatisfied) "
                    f"in state {format_state(state)}"
                )
                continue
            back = inv.apply(after)
            if back != state:
                extra, missing = diff_states(back, state)
                yield ga, (
                    f"{ga} then {inv}: state not restored (extra {extra}, missing {missing}) "
                    f"from state {format_state(state)}"
                )


def require_inverse_map(domain, task: Task, states: Iterable[State] | None = None) -> None:
    """Raise an InputError naming the domain file and ``inverse.<action>`` at the first violation.

    ``states`` defaults to `sample_states` of ``task`` (10 walks of 25 steps, seed 0). Command-line
    entry points call this on a domain's first problem, so a wrong map in a domain.yaml fails before
    any episode instead of silently misjudging steps.
    """
    if states is None:
        states = sample_states(task, walks=10, length=25, seed=0)
    for ga, message in _violations(domain, task, states):
        raise InputError(f"inverse.{ga.name}: does not undo the action: {message}", source=str(domain.spec_path))


def sample_states(task: Task, walks: int = 20, length: int = 30, seed: int = 0) -> list[State]:
    """Distinct reachable states, the initial one first, from ``walks`` random walks of ``length`` steps.

    Each step picks uniformly among the applicable ground actions (in the task's stable order), so the
    result depends only on the task and ``seed``.
    """
    rng = random.Random(seed)
    seen: dict[State, None] = {task.init: None}
    for _ in range(walks):
        state = task.init
        for _ in range(length):
            succ = [t for _, t in task.successors(state)]
            if not succ:
                break
            state = rng.choice(succ)
            seen.setdefault(state, None)
    return list(seen)
