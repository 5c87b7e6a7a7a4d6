"""`ip_runtime.sim.lifting`: the parser's formulas of tiny PDDL domains and problems read into lifted formulas and
schema fields: a precondition split into literals, (in)equalities and the rest; effects into unconditional adds and
deletes, `LiftedEffect`s (forall/when flattened, one per variables and condition) and the action cost; ``:init`` and
goal literals; terms' types. Constructs outside the classical fragment (oneof, costs inside forall/when, a cost that
is neither a number nor a function term, a non-literal in ``:init``) are refused in one line naming them."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
from pddl.logic import Predicate, Variable
from pddl.logic.base import And, Not, OneOf

from ip_runtime.core.errors import InputError
from ip_runtime.sim.actions import LiftedEffect
from ip_runtime.sim.lifting import (
    is_cost,
    lift,
    lift_effect,
    literals,
    split_precondition,
    type_of,
)
from ip_runtime.sim.parse import read_domain, read_problem

DOMAIN = """(define (domain t)
 (:requirements :adl :action-costs :numeric-fluents)
 (:types block ball)
 (:constants table - block)
 (:predicates (on ?x ?y - block) (clear ?x - block) (held ?x - block) (p) (q) (at ?x ?y - block)
              (kind ?e - (either block ball)))
 (:functions (total-cost) - number (weight ?x - block) - number)
 (:action a :parameters ({params})
   :precondition {pre}
   :effect {eff}))"""

PROBLEM = """(define (problem p1) (:domain t) (:objects a b - block)
 (:init (on a b) (clear a) (= (total-cost) 0) {extra})
 (:goal (and (on a b) (not (clear b)))))"""


def action(pre: str = "(p)", eff: str = "(q)", params: str = "?x ?y - block"):
    d, _ = read_domain(DOMAIN.format(pre=pre, eff=eff, params=params), "t.pddl")
    (a,) = d.actions
    return a


# ----------------------------------------------------------------------------------------- preconditions
def test_split_precondition_sorts_literals_equalities_and_the_rest():
    a = action("(and (clear ?x) (not (held ?y)) (= ?x ?y) (not (= ?x table)) (or (on ?x ?y) (clear ?y))"
               " (forall (?z - block) (clear ?z)) (imply (clear ?x) (held ?y)) (exists (?w ?v - block) (on ?w ?v)))")
    pos, neg, eq, rest = split_precondition(a.precondition, "W")
    assert pos == [("clear", ("?x",))] and neg == [("held", ("?y",))]
    assert eq == [(True, "?x", "?y"), (False, "?x", "table")]
    assert rest == ("and", (
        ("or", (("atom", "on", ("?x", "?y")), ("atom", "clear", ("?y",)))),
        ("forall", (("?z", "block"),), ("atom", "clear", ("?z",))),
        ("imply", ("atom", "clear", ("?x",)), ("atom", "held", ("?y",))),
        ("exists", (("?v", "block"), ("?w", "block")), ("atom", "on", ("?w", "?v"))),  # variables in name order
    ))


def test_split_precondition_flattens_nested_conjunctions_and_keeps_one_rest_unwrapped():
    a = action("(and (on ?x table) (and (p) (or (q) (and (p) (clear ?x)))))")
    assert split_precondition(a.precondition, "W") == (
        [("on", ("?x", "table")), ("p", ())], [], [],
        ("or", (("atom", "q", ()), ("and", (("atom", "p", ()), ("atom", "clear", ("?x",)))))))


def test_an_empty_precondition_has_no_part():
    assert split_precondition(action("()").precondition, "W") == ([], [], [], None)
    assert split_precondition(action("(and)").precondition, "W") == ([], [], [], None)
    assert split_precondition(None, "W") == ([], [], [], None)


def test_lift_refuses_a_construct_outside_the_classical_fragment_naming_it():
    x = Variable("x", ["block"])
    with pytest.raises(InputError) as ei:
        lift(OneOf(Predicate("p", x), Predicate("q", x)), "t.pddl: action a precondition")
    assert str(ei.value) == "t.pddl: action a precondition: unsupported construct OneOf: (oneof (p ?x) (q ?x))"


# ----------------------------------------------------------------------------------------------- effects
def test_lift_effect_reads_adds_deletes_conditional_effects_and_costs():
    a = action(eff="(and (held ?x) (not (clear ?x)) (forall (?z - block) (when (on ?z ?x) (and (clear ?z)"
                   " (not (on ?z ?x))))) (when (clear ?y) (held ?y)) (increase (total-cost) 3)"
                   " (increase (total-cost) (weight ?x)))")
    add, delete, effects, cost = lift_effect(a.effect, "W")
    assert add == [("held", ("?x",))] and delete == [("clear", ("?x",))]
    assert effects == (
        LiftedEffect((("?z", "block"),), ("atom", "on", ("?z", "?x")), (("clear", ("?z",)),), (("on", ("?z", "?x")),)),
        LiftedEffect((), ("atom", "clear", ("?y",)), (("held", ("?y",)),), ()),
    )
    assert cost == ("sum", (3, ("fn", "weight", ("?x",))))


def test_effects_of_one_variables_and_condition_merge_into_one():
    a = action(eff="(and (forall (?z - block) (when (p) (held ?z))) (forall (?z - block) (when (p) (not (clear ?z))))"
                   " (forall (?z - block) (when (q) (held ?z))))")
    _, _, effects, cost = lift_effect(a.effect, "W")
    assert effects == (LiftedEffect((("?z", "block"),), ("atom", "p", ()), (("held", ("?z",)),), (("clear", ("?z",)),)),
                       LiftedEffect((("?z", "block"),), ("atom", "q", ()), (("held", ("?z",)),), ()))
    assert cost is None


def test_nested_foralls_add_their_variables_outer_first():
    a = action(eff="(forall (?z - block) (forall (?w - block) (when (and (on ?z ?w) (p)) (at ?z ?w))))")
    assert lift_effect(a.effect, "W") == ([], [], (LiftedEffect(
        (("?z", "block"), ("?w", "block")), ("and", (("atom", "on", ("?z", "?w")), ("atom", "p", ()))),
        (("at", ("?z", "?w")),), ()),), None)


@pytest.mark.parametrize("amount, cost", [("3", 3), ("3.0", 3), ("2.5", 2.5)])
def test_a_numeric_cost_is_an_int_when_it_is_whole(amount, cost):
    _, _, _, got = lift_effect(action(eff=f"(increase (total-cost) {amount})").effect, "W")
    assert got == cost and type(got) is type(cost)


def test_an_empty_effect_has_no_part():
    assert lift_effect(action(eff="()").effect, "W") == ([], [], (), None)
    assert lift_effect(None, "W") == ([], [], (), None)


@pytest.mark.parametrize("eff, message", [
    ("(forall (?z - block) (increase (total-cost) 1))", "action costs inside forall/when effects are not supported"),
    ("(when (p) (increase (total-cost) 1))", "action costs inside forall/when effects are not supported"),
    ("(increase (total-cost) (+ 1 2))", "action costs must be a number or a function term, got (+ 1 2)"),
])
def test_a_cost_effect_outside_the_fragment_is_refused(eff, message):
    with pytest.raises(InputError) as ei:
        lift_effect(action(eff=eff).effect, "t.pddl: action a effect")
    assert str(ei.value) == f"t.pddl: action a effect: {message}"


def test_a_non_deterministic_or_non_literal_effect_is_refused_naming_it():
    x = Variable("x", ["block"])
    with pytest.raises(InputError) as ei:
        lift_effect(OneOf(Predicate("p", x), Predicate("q", x)), "W")
    assert str(ei.value) == "W: non-deterministic effects (oneof) are not supported: (oneof (p ?x) (q ?x))"
    with pytest.raises(InputError) as ei:
        lift_effect(Not(And(Predicate("p", x), Predicate("q", x))), "W")
    assert str(ei.value) == "W: unsupported effect Not: (not (and (p ?x) (q ?x)))"


def test_a_refused_construct_is_quoted_on_one_line_cut_to_120_characters():
    x = Variable("x", ["block"])
    long = OneOf(*(Predicate(f"predicate-with-a-long-name-{k}", x) for k in range(8)))
    with pytest.raises(InputError) as ei:
        lift(long, "W")
    quoted = str(ei.value).removeprefix("W: unsupported construct OneOf: ")
    assert len(quoted) == 123 and quoted.endswith("...") and quoted.startswith("(oneof (predicate-with-a-long-name-")


# ----------------------------------------------------------------------------------------- init and goal
def test_literals_of_init_skip_the_initial_cost_and_goal_splits_by_sign():
    action()  # the domain the problem names
    p = read_problem(PROBLEM.format(extra=""), "p.pddl")
    pos, neg = literals(list(p.init), "p.pddl: :init")
    assert sorted(pos) == [("clear", ("a",)), ("on", ("a", "b"))] and neg == []
    assert literals(p.goal, "p.pddl: :goal") == ([("on", ("a", "b"))], [("clear", ("b",))])
    assert literals(None, "W") == ([], [])


def test_literals_of_a_single_literal_and_of_nested_conjunctions():
    x = Variable("x", ["block"])
    assert literals(Predicate("p", x), "W") == ([("p", ("?x",))], [])
    assert literals(And(Predicate("p", x), And(Not(Predicate("q", x)), Predicate("r", x))), "W") == (
        [("p", ("?x",)), ("r", ("?x",))], [("q", ("?x",))])


def test_init_with_a_numeric_fluent_is_refused_naming_it():
    action()
    p = read_problem(PROBLEM.format(extra="(= (weight a) 3)"), "p.pddl")
    with pytest.raises(InputError) as ei:
        literals(list(p.init), "p.pddl: :init")
    assert str(ei.value) == "p.pddl: :init: only literals are allowed here, got EqualTo: (= (weight a) 3)"


def test_is_cost_is_only_the_total_cost_increase_and_initial_value():
    action()
    p = read_problem(PROBLEM.format(extra="(= (weight a) 3)"), "p.pddl")
    by_text = {str(f): is_cost(f) for f in p.init}
    assert by_text == {"(on a b)": False, "(clear a)": False, "(= (total-cost) 0)": True, "(= (weight a) 3)": False}
    assert is_cost(action(eff="(increase (total-cost) 1)").effect) is True
    assert is_cost(action(eff="(increase (weight ?x) 1)").effect) is False


# ----------------------------------------------------------------------------------------------- terms
def test_type_of_a_term():
    a = action(params="?x - block ?e - (either block ball) ?u")
    assert [(str(v), type_of(v)) for v in a.parameters] == [
        ("?x", "block"), ("?e", "(either ball block)"), ("?u", "object")]  # either-types sorted
