"""Semantics of every action of the three domains, their quirks, and the compiled path's agreement."""

from __future__ import annotations

import random

import pytest
from sim_helpers import DOMAINS, make_task

from ip_runtime.domains import load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.generators import generate
from ip_runtime.sim.compiled import CompiledTask
from ip_runtime.sim.model import GroundAction, Task


def step(task: Task, text: str, state) -> frozenset[str]:
    ga = task.parse_action(text)
    assert ga.applicable(state), (text, ga.unsatisfied(state))
    return ga.apply(state)


# ------------------------------------------------------------------------------------------- blocksworld
BW_INIT = ["(arm-empty)", "(on-table b1)", "(on b2 b1)", "(clear b2)", "(on-table b3)", "(clear b3)"]


@pytest.fixture(scope="module")
def bw() -> Task:
    return make_task("blocksworld", 3, BW_INIT, ["(on b1 b2)", "(on b2 b3)", "(on-table b3)"])


def test_blocksworld_pickup_putdown(bw):
    s = step(bw, "(pickup b3)", bw.init)
    assert s == frozenset({"(on-table b1)", "(on b2 b1)", "(clear b2)", "(holding b3)"})
    s2 = step(bw, "(putdown b3)", s)
    assert s2 == bw.init


def test_blocksworld_stack_unstack(bw):
    s = step(bw, "(unstack b2 b1)", bw.init)
    assert s == frozenset({"(on-table b1)", "(clear b1)", "(holding b2)", "(on-table b3)", "(clear b3)"})
    s2 = step(bw, "(stack b2 b3)", s)
    assert s2 == frozenset({"(arm-empty)", "(on-table b1)", "(clear b1)", "(on b2 b3)", "(clear b2)", "(on-table b3)"})
    assert step(bw, "(unstack b2 b3)", s2) == frozenset(
        {"(on-table b1)", "(clear b1)", "(holding b2)", "(on-table b3)", "(clear b3)"}
    )


def test_blocksworld_every_unsatisfied_precondition_listed(bw):
    s = step(bw, "(pickup b3)", bw.init)  # holding b3; b1 under b2
    assert bw.parse_action("(pickup b1)").unsatisfied(s) == ["(arm-empty)", "(clear b1)"]
    assert bw.parse_action("(unstack b1 b2)").unsatisfied(s) == ["(arm-empty)", "(clear b1)", "(on b1 b2)"]
    assert bw.parse_action("(stack b2 b1)").unsatisfied(bw.init) == ["(clear b1)", "(holding b2)"]
    assert bw.parse_action("(putdown b1)").unsatisfied(bw.init) == ["(holding b1)"]


def test_blocksworld_goal_is_a_full_tower(bw):
    assert not bw.is_goal(bw.init)
    s = bw.init
    for a in ["(unstack b2 b1)", "(stack b2 b3)", "(pickup b1)", "(stack b1 b2)"]:
        s = step(bw, a, s)
    assert bw.is_goal(s) and bw.unsatisfied_goals(s) == []


# -------------------------------------------------------------------------------------------- ballmoving
@pytest.fixture(scope="module")
def bm() -> Task:
    init = ["(arm-empty)", "(robot-at robot1 room1)", "(at ball1 room1)", "(at ball2 room3)"]
    return make_task("ballmoving", 2, init, ["(at ball1 room2)", "(at ball2 room3)"])


def test_ballmoving_move_pick_drop(bm):
    s = step(bm, "(pick ball1 room1)", bm.init)
    assert s == frozenset({"(robot-at robot1 room1)", "(carry robot1 ball1)", "(at ball2 room3)"})
    s = step(bm, "(move robot1 room1 room2)", s)
    assert "(robot-at robot1 room2)" in s and "(robot-at robot1 room1)" not in s
    s = step(bm, "(drop ball1 room2)", s)
    assert s == frozenset({"(arm-empty)", "(robot-at robot1 room2)", "(at ball1 room2)", "(at ball2 room3)"})
    assert bm.is_goal(s)


def test_ballmoving_move_to_same_room_keeps_robot_at(bm):
    # delete before add: (robot-at robot1 room1) is deleted and added again, so it stays true
    assert step(bm, "(move robot1 room1 room1)", bm.init) == bm.init


def test_ballmoving_two_argument_pick_and_unsatisfied(bm):
    ga = bm.parse_action("(pick ball2 room3)")
    assert ga.args == ("ball2", "room3")
    assert ga.unsatisfied(bm.init) == ["(robot-at robot1 room3)"]
    s = step(bm, "(pick ball1 room1)", bm.init)
    assert bm.parse_action("(pick ball2 room1)").unsatisfied(s) == ["(arm-empty)", "(at ball2 room1)"]
    assert bm.parse_action("(drop ball2 room2)").unsatisfied(s) == ["(carry robot1 ball2)", "(robot-at robot1 room2)"]
    with pytest.raises(InputError, match="takes 2 arguments"):
        bm.parse_action("(pick robot1 ball1 room1)")


# ----------------------------------------------------------------------------------------------- cooking
@pytest.fixture(scope="module")
def ck() -> Task:
    goal = ["(contain pot1 ingredient1)", "(contain pot2 ingredient1)", "(contain pot2 ingredient2)"]
    neg = [f"(contain pot{p} ingredient{i})" for p in (1, 2) for i in range(1, 7)]
    neg = [a for a in neg if a not in goal]
    return make_task("cooking", 2, ["(arm-empty)"], goal, neg)


def test_cooking_pick_putdown_add(ck):
    s = step(ck, "(pick ingredient1)", ck.init)
    assert s == frozenset({"(holding ingredient1)", "(picked ingredient1)"})
    s2 = step(ck, "(add ingredient1 pot1)", s)
    assert s2 == s | {"(contain pot1 ingredient1)"}
    assert step(ck, "(add ingredient1 pot1)", s2) == s2  # adding again changes nothing
    s3 = step(ck, "(putdown ingredient1)", s2)
    assert s3 == frozenset({"(arm-empty)", "(picked ingredient1)", "(contain pot1 ingredient1)"})


def test_cooking_pick_once_with_negative_literal_rendering(ck):
    s = step(ck, "(putdown ingredient1)", step(ck, "(pick ingredient1)", ck.init))
    again = ck.parse_action("(pick ingredient1)")
    assert not again.applicable(s)
    assert again.unsatisfied(s) == ["(not (picked ingredient1))"]
    held = step(ck, "(pick ingredient2)", s)
    assert ck.parse_action("(pick ingredient1)").unsatisfied(held) == ["(arm-empty)", "(not (picked ingredient1))"]


def test_cooking_held_ingredient_goes_into_several_pots(ck):
    s = step(ck, "(pick ingredient1)", ck.init)
    s = step(ck, "(add ingredient1 pot1)", s)
    s = step(ck, "(add ingredient1 pot2)", s)
    assert {"(contain pot1 ingredient1)", "(contain pot2 ingredient1)"} <= s
    assert ck.parse_action("(add ingredient2 pot1)").unsatisfied(s) == ["(holding ingredient2)"]


def test_cooking_exact_match_goal_fails_with_an_extra_ingredient(ck):
    s = ck.init
    for a in ["(pick ingredient1)", "(add ingredient1 pot1)", "(add ingredient1 pot2)", "(putdown ingredient1)",
              "(pick ingredient2)", "(add ingredient2 pot2)"]:
        s = step(ck, a, s)
    assert ck.is_goal(s)
    extra = step(ck, "(add ingredient2 pot1)", s)
    assert not ck.is_goal(extra)
    assert ck.unsatisfied_goals(extra) == ["(not (contain pot1 ingredient2))"]


def test_cooking_virtual_remove_is_not_a_ground_action(ck):
    assert all(ga.name != "remove" for ga in ck.ground_actions)
    rm = ck.ground("remove", ["ingredient1", "pot1"])
    s = step(ck, "(add ingredient1 pot1)", step(ck, "(pick ingredient1)", ck.init))
    assert rm.applicable(s) and "(contain pot1 ingredient1)" not in rm.apply(s)


# ------------------------------------------------------------------------------------------------- names
def test_unknown_names_and_arity_are_input_errors(bw):
    for bad, msg in [("(fly b1)", "unknown action"), ("(pickup b9)", "unknown object"),
                     ("(pickup b1 b2)", "takes 1 arguments"), ("pickup b1", "not an atom"),
                     ("(pickup (b1))", "not an atom")]:
        with pytest.raises(InputError, match=msg):
            bw.parse_action(bad)


def test_case_and_spacing_are_normalised(bw):
    assert str(bw.parse_action("( PickUp   B3 )")) == "(pickup b3)"


# ---------------------------------------------------------------------------------------- compiled path
@pytest.mark.parametrize("name", DOMAINS)
def test_compiled_agrees_with_model_on_random_walks(name):
    domain = load_domain(name)
    for problem in generate(domain, 3, 3, seed=7):
        task = problem.task(domain)
        ct = CompiledTask(task)
        rng = random.Random(problem.problem_id)
        s, cs = task.init, ct.init
        assert ct.decode(cs) == s and ct.encode(s) == cs
        for _ in range(400):
            k = rng.randrange(len(ct.actions))
            ga: GroundAction = task.ground_actions[k]
            ca = ct.actions[k]
            assert ca.action is ga
            assert ca.applicable(cs) == ga.applicable(s)
            if ga.applicable(s):
                s, cs = ga.apply(s), ca.apply(cs)
            assert ct.decode(cs) == s
            assert ct.is_goal(cs) == task.is_goal(s)
        succ = sorted((str(ga), t) for ga, t in task.successors(s))
        csucc = sorted((str(ca.action), ct.decode(t)) for ca, t in ct.successors(cs))
        assert succ == csucc
