"""`ip_runtime.sim.checks`: checking an inverse map on sampled states. The shipped maps (gripper's hand-written one too)
restore every sampled state, `sample_states` is deterministic per seed, and a wrong map or a missing virtual inverse is
caught with the state it fails to restore."""

from __future__ import annotations

import os

import pytest
from support.domain_copies import _copy, _edit
from support.sim_helpers import DOMAINS

from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.sim.checks import check_inverse_map, sample_states

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")


# ------------------------------------------------------------------------------------------ inverse map
@pytest.mark.parametrize("name", DOMAINS)
def test_inverse_map_restores_every_sampled_state(name):
    domain = load_domain(name)
    total = 0
    for problem in generate(domain, 3, 2, seed=3):
        task = problem.task(domain)
        states = sample_states(task, walks=10, length=25, seed=1)
        assert states[0] == task.init and len(states) == len(set(states)) > 20
        assert check_inverse_map(domain, task, states) == []
        total += len(states)
    assert total > 40

def test_sample_states_is_deterministic():
    domain = load_domain("blocksworld")
    task = generate(domain, 4, 1, seed=0)[0].task(domain)
    assert sample_states(task, 5, 20, seed=2) == sample_states(task, 5, 20, seed=2)
    assert sample_states(task, 5, 20, seed=2) != sample_states(task, 5, 20, seed=3)

def test_a_wrong_inverse_map_is_caught(tmp_path):
    path = _edit(_copy(tmp_path, "blocksworld"), lambda raw: raw["inverse"]["stack"].__setitem__("args", [1, 0]))
    domain = load_domain(path)
    task = generate(domain, 3, 1, seed=0)[0].task(domain)
    bad = check_inverse_map(domain, task, sample_states(task, 10, 25, seed=1))
    assert bad and all(v.startswith("(stack ") for v in bad)
    assert "then (unstack" in bad[0]

def test_cooking_irreversible_pick_needs_its_virtual_inverse(tmp_path):
    path = _edit(_copy(tmp_path, "cooking"), lambda raw: raw["inverse"].__setitem__("pick", {"action": "putdown", "args": [0]}))
    domain = load_domain(path)
    task = generate(domain, 3, 1, seed=0)[0].task(domain)
    bad = check_inverse_map(domain, task, sample_states(task, 5, 10, seed=0))
    assert bad and "state not restored" in bad[0] and "picked" in bad[0]


def test_inverse_map_holds_over_sampled_states():
    d = load_domain("gripper")
    total = 0
    for n in (3, 4):
        for problem in generate(d, n, 2, seed=5):
            task = problem.task(d)
            states = sample_states(task, walks=10, length=25, seed=1)
            assert len(states) > 20
            assert check_inverse_map(d, task, states) == []
            total += len(states)
    assert total > 80
    assert str(d.inverse(task.parse_action("(move room1 room2)"))) == "(move room2 room1)"
    assert str(d.inverse(task.parse_action("(pick ball1 room2 right)"))) == "(drop ball1 room2 right)"
