"""Random walks in every shipped IPC domain, each state compared with unified-planning's simulator.

For every problem of every folder under ``tests/data/ipc/`` (unedited public files): seeded random walks
take, at each state, the first ground action our simulator applies in a random order of all of them; at
every state unified-planning's ``SequentialSimulator`` must agree that the chosen action applies and that a
few of the ones passed over do not, must agree on some type-correct actions drawn at random (applicable or
not), and after the step both must hold the same atoms (compared on the fluents some action can change,
names case-insensitive; the static ones are compared once, at the start)
and agree whether the goal holds. Derived predicates: the basic fluents are compared (unified-planning 1.3
does not expose derived values). Where unified-planning cannot read a file (``(either ...)`` types,
``:derived``), the reference is our compiled path (`CompiledTask`) instead, and the test says so in its id.
Bounded: at most ``BUDGET_S`` seconds of walking per problem.
"""

from __future__ import annotations

import random
import time
from itertools import product
from pathlib import Path

import pytest
from ipc_data import derived_predicates, folders, problems, up_env, up_problem

from ip_runtime.sim.model import Task, parse_atom

WALKS = 3
STEPS = 12
PROBES = 4  # random type-correct actions checked per state, applicable or not
BUDGET_S = 1.0
MAX_GROUND_FLUENTS = 40_000

CASES = [(f.name, p.name) for f in folders() for p in problems(f)]


def _atom(name: str, args) -> str:
    return "(" + " ".join([name.lower(), *(str(a).lower() for a in args)]) + ")"


class UPSide:
    """unified-planning's simulator on one problem, its atoms named as ours are (lower case)."""

    def __init__(self, problem) -> None:
        from unified_planning.shortcuts import SequentialSimulator

        up_env()
        self.problem = problem
        self.sim = SequentialSimulator(problem, name="sequential_simulator")
        self.objects = {o.name.lower(): o for o in problem.all_objects}
        self.actions = {a.name.lower(): a for a in problem.actions}
        changing = set()
        for a in problem.actions:
            for e in a.effects:
                changing.add(e.fluent.fluent().name)
        self.fluents = []
        for f in problem.fluents:
            if not f.type.is_bool_type() or f.name not in changing:
                continue  # numeric fluents (total-cost) are not state; static ones: see static_init
            pools = [list(problem.objects(p.type)) for p in f.signature]
            self.fluents.extend((f(*objs), _atom(f.name, [o.name for o in objs])) for objs in product(*pools))
        assert len(self.fluents) <= MAX_GROUND_FLUENTS, f"{len(self.fluents)} ground fluents: too many to compare"
        self.changing = {f.name.lower() for f in problem.fluents if f.name in changing}
        # the static atoms that hold initially: the file's explicit initial values (closed world)
        self.static_init = frozenset(
            _atom(k.fluent().name, [a.object().name for a in k.args])
            for k, v in problem.explicit_initial_values.items()
            if k.is_fluent_exp() and k.fluent().type.is_bool_type() and k.fluent().name not in changing
            and v.is_true()
        )

    def init(self):
        return self.sim.get_initial_state()

    def atoms(self, state, ground) -> frozenset[str]:
        return frozenset(text for expr, text in ground if state.get_value(expr).bool_constant_value())

    def instance(self, text: str):
        name, args = parse_atom(text)
        return self.actions[name.lower()], tuple(self.objects[a.lower()] for a in args)

    def applicable(self, state, text: str) -> bool:
        from unified_planning.exceptions import UPInvalidActionError, UPUsageError

        action, params = self.instance(text)
        try:
            return bool(self.sim.is_applicable(state, action, params))
        except UPInvalidActionError:  # its grounding simplified a static precondition to false
            return False
        except UPUsageError:
            # not type-correct in unified-planning's reading: `object` listed among the types (LLM+P's
            # gripper) is a type of its own there, the root type for us and Fast Downward; such an action
            # does not exist for unified-planning, so it does not apply (if ours applied it, the walk's
            # check of the chosen action fails)
            return False

    def apply(self, state, text: str):
        action, params = self.instance(text)
        return self.sim.apply(state, action, params)

    def is_goal(self, state) -> bool:
        return bool(self.sim.is_goal(state))

    def random_action(self, rng: random.Random) -> str | None:
        """A type-correct ground action drawn at random (applicable or not)."""
        action = rng.choice(list(self.problem.actions))
        args = []
        for p in action.parameters:
            pool = list(self.problem.objects(p.type))
            if not pool:
                return None
            args.append(rng.choice(pool).name)
        return _atom(action.name, args)


class CompiledSide:
    """Our compiled path as the reference where unified-planning cannot read the files."""

    def __init__(self, task: Task) -> None:
        from ip_runtime.sim.compiled import CompiledTask

        self.c = CompiledTask(task)
        self.task = task

    def init(self):
        return self.c.init

    def applicable(self, s, text: str) -> bool:
        ca = self.c.by_text.get(text)
        return ca is not None and ca.applicable(s)

    def apply(self, s, text: str):
        return self.c.by_text[text].apply(s)

    def is_goal(self, s) -> bool:
        return bool(self.c.is_goal(s))

    def state(self, s) -> frozenset[str]:
        return frozenset(self.c.decode(s))

    def random_action(self, rng: random.Random) -> str | None:
        acts = self.c.actions
        return str(rng.choice(acts).action) if acts else None


def _ours(task: Task, state, text: str) -> bool:
    """Does our simulator apply the action ``text`` in ``state`` (its one plan-simulation routine)?"""
    return task.simulate([task.parse_action(text)], state).ok


@pytest.mark.parametrize("folder,problem", CASES, ids=[f"{f}/{p}" for f, p in CASES])
def test_random_walks_agree_with_unified_planning(folder, problem):
    d = Path(__file__).resolve().parent / "data" / "ipc" / folder
    domain, prob = d / "domain.pddl", d / problem
    task = Task.load(domain, prob)  # our reading must succeed: these are published files planners read
    derived = derived_predicates(domain)
    up = up_problem(domain, prob)
    rng = random.Random(f"{folder}/{problem}")
    compared = probes = 0
    if isinstance(up, Exception):
        ref = CompiledSide(task)

        def same(ours, theirs):
            basic = frozenset(a for a in ours if parse_atom(a)[0] not in derived)
            assert basic == frozenset(a for a in ref.state(theirs) if parse_atom(a)[0] not in derived)
    else:
        ref = UPSide(up)
        ours_static = frozenset(a for a in task.init if parse_atom(a)[0] not in ref.changing | derived)
        assert ours_static == ref.static_init, "static atoms of the initial state differ"

        def same(ours, theirs):
            mine = frozenset(a for a in ours if parse_atom(a)[0] in ref.changing and parse_atom(a)[0] not in derived)
            assert mine == ref.atoms(theirs, ref.fluents)

    deadline = time.perf_counter() + BUDGET_S
    for _ in range(WALKS):
        ours, theirs = task.init, ref.init()
        same(ours, theirs)
        for _ in range(STEPS):
            if time.perf_counter() > deadline:
                break
            assert task.is_goal(ours) == ref.is_goal(theirs)
            for _ in range(PROBES):
                text = ref.random_action(rng)
                if text is not None:
                    assert _ours(task, ours, text) == ref.applicable(theirs, text), text
                    probes += 1
            # the first applicable action, ours deciding, in a random order of all ground actions; the
            # inapplicable ones passed over on the way are checked against the reference too (a few)
            order = list(task.ground_actions)
            rng.shuffle(order)
            chosen, passed = None, 0
            for ga in order:
                trace = task.simulate([ga], ours)
                if trace.ok:
                    chosen = ga
                    break
                if passed < PROBES:
                    assert not ref.applicable(theirs, str(ga)), f"the reference applies {ga}, we do not"
                    passed += 1
                    probes += 1
            if chosen is None:
                break
            text = str(chosen)
            assert ref.applicable(theirs, text), f"we apply {text}, the reference does not"
            ours, theirs = trace.final, ref.apply(theirs, text)
            assert theirs is not None, text
            same(ours, theirs)
            compared += 1
    assert compared >= 1 or not any(task.simulate([ga]).ok for ga in task.ground_actions), "no step compared"
    assert probes >= 1
