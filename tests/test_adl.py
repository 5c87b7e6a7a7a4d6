"""The classical PDDL fragment beyond STRIPS: reading quirks, semantics against unified-planning, the
compiled path, derived predicates, action costs and the feedback on complex preconditions."""

from __future__ import annotations

import json
import logging
import random
from pathlib import Path

import pytest

from ip_runtime.cli.validate import main
from ip_runtime.core.errors import InputError
from ip_runtime.validation.external import validate_plan
from ip_runtime.sim.compiled import CompiledTask
from ip_runtime.sim.model import DomainModel, ProblemModel, Task

DATA = Path(__file__).parent / "data" / "adl"
ROOMS = (DATA / "rooms-domain.pddl", DATA / "rooms-p01.pddl")
TOLL = (DATA / "tollroad-domain.pddl", DATA / "tollroad-p01.pddl")
REACH = (DATA / "reach-domain.pddl", DATA / "reach-p01.pddl")


def _up_problem(domain: Path, problem: Path):
    from unified_planning.io import PDDLReader

    return PDDLReader().parse_problem(str(domain), str(problem))


def _up_atoms(up, state, atoms):
    """The atoms (of ``atoms``) true in unified-planning's ``state``."""
    out = set()
    for a in atoms:
        name, *args = a[1:-1].split()
        f = up.fluent(name)
        expr = f(*[up.object(o) for o in args]) if args else f()
        if state.get_value(expr).bool_constant_value():
            out.add(a)
    return out


def test_rooms_walks_agree_with_unified_planning_state_by_state():
    """Random walks in the ADL toy domain: after every step the state equals unified-planning's, and so
    does the applicability of every ground action in every state (conditional, universal, nested effects,
    or/imply/exists/forall, (not (= ..)), constants)."""
    from unified_planning.shortcuts import SequentialSimulator

    task = Task.load(*ROOMS)
    up = _up_problem(*ROOMS)
    ct = CompiledTask(task)
    atoms = ct.atoms
    by_name = {a.name: a for a in up.actions}
    objects = {o.name: o for o in up.all_objects}
    rng = random.Random(0)
    compared = applied = 0
    with SequentialSimulator(up, name="sequential_simulator") as sim:
        for walk in range(6):
            state, ups, s = task.init, sim.get_initial_state(), ct.init
            assert _up_atoms(up, ups, atoms) == set(state)
            for _ in range(12):
                applicable = []
                for ga in task.ground_actions:
                    mine = ga.applicable(state)
                    theirs = sim.is_applicable(ups, by_name[ga.name], [objects[o] for o in ga.args])
                    assert mine == bool(theirs), f"{ga} in {sorted(state)}"
                    assert ct.by_text[str(ga)].applicable(s) == mine
                    compared += 1
                    if mine:
                        applicable.append(ga)
                if not applicable:
                    break
                ga = rng.choice(applicable)
                state = ga.apply(state)
                ups = sim.apply(ups, by_name[ga.name], [objects[o] for o in ga.args])
                s = ct.by_text[str(ga)].apply(s)
                applied += 1
                assert _up_atoms(up, ups, atoms) == set(state), f"after {ga}"
                assert ct.decode(s) == state
                assert task.is_goal(state) == bool(sim.is_goal(ups)) == ct.is_goal(s)
    assert applied >= 40 and compared > 1000
    # the domain has what it is meant to test
    kinds = {ga.name for ga in task.ground_actions if not ga.is_strips}
    assert {"move", "pick", "switch", "sweep", "paint-all"} <= kinds


def test_rooms_plan_verdicts_agree_with_unified_planning(tmp_path):
    from sim_helpers import up_verdict

    up = _up_problem(*ROOMS)
    task = Task.load(*ROOMS)
    good = ["(pick r1 b1 hall)", "(move r1 hall kitchen)", "(drop r1 b1)", "(sweep r1)"]
    plans = {
        "good": good,
        "no drop": good[:2] + good[3:],  # the forall goal (nothing carried) is false
        "swapped": [good[1], good[0], *good[2:]],  # pick in the wrong room
        "same room": ["(move r1 hall hall)"],  # (not (= ?from ?to))
        "paint": ["(paint-all r1 hall)", "(pick r1 b1 hall)"],  # ok: paint-all darkens every room ...
        "paint then sweep": ["(paint-all r1 hall)", "(sweep r1)"],  # ... so the exists of sweep fails
    }
    for label, plan in plans.items():
        r = validate_plan(None, task, [task.parse_action(a) for a in plan])
        valid, first = up_verdict(up, plan)
        assert (r.valid, r.first_failure) == (valid, first), label


def test_quirks_are_accepted_with_one_warning_line_naming_file_and_quirk(caplog, tmp_path):
    text = ROOMS[0].read_text()
    path = tmp_path / "rooms.pddl"
    path.write_text(text)
    with caplog.at_level(logging.WARNING, logger="ip_runtime.sim.model"):
        model = DomainModel.load(path)
        DomainModel.load(path)  # once per file and process
    lines = [r.getMessage() for r in caplog.records]
    assert len(lines) == 1, lines
    assert lines[0].startswith(f"{path}: accepted as planners read it: requirements used but not declared: ")
    for req in (":disjunctive-preconditions", ":universal-preconditions", ":existential-preconditions",
                ":conditional-effects", ":equality"):
        assert req in lines[0]
    assert "'object' listed among the types" in lines[0]
    assert model.name == "rooms-adl" and "object" not in model.types and model.constants == {"hall": "room"}
    # no :requirements at all, an empty (:predicates), upper case everywhere
    bare = tmp_path / "bare.pddl"
    bare.write_text("(define (domain Bare)\n (:types thing)\n (:predicates)\n (:action NOP :parameters (?t - thing)"
                    " :precondition (= ?t ?t) :effect ()))")
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="ip_runtime.sim.model"):
        m = DomainModel.load(bare)
    assert m.name == "bare" and list(m.schemas) == ["nop"]
    [line] = [r.getMessage() for r in caplog.records]
    assert "no :requirements; inferred: :typing :equality" in line and "an empty (:predicates)" in line
    # a clean file warns nothing
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="ip_runtime.sim.model"):
        DomainModel.load(TOLL[0])
    assert not caplog.records


def test_domain_yaml_name_is_compared_case_insensitively(tmp_path):
    from ip_runtime.domains import load_domain

    folder = tmp_path / "Storage"
    folder.mkdir()
    (folder / "domain.pddl").write_text(TOLL[0].read_text().replace("(domain tollroad)", "(domain TollRoad-Propositional)"))
    (folder / "domain.yaml").write_text("name: TollRoad-Propositional\n")
    d = load_domain(folder)
    assert d.name == "tollroad-propositional" == d.model.name


@pytest.mark.parametrize("edit, message", [
    (lambda t: t.replace("(:action rest", "(:durative-action rest"), "durative actions, processes and events are not supported (:durative-action)"),
    (lambda t: t.replace(":precondition (at ?a)", ":precondition (and (at ?a) (> (toll ?a ?a) 1))"),
     "action rest precondition: numeric fluents are not supported (only action costs"),
    (lambda t: t.replace("(increase (total-cost) 1)", "(decrease (toll ?a ?a) 1)"),
     "action rest effect: numeric fluents are not supported"),
])
def test_numeric_and_temporal_constructs_are_refused_in_one_line(tmp_path, capsys, edit, message):
    dom = tmp_path / "d.pddl"
    dom.write_text(edit(TOLL[0].read_text()))
    plan = tmp_path / "p.plan"
    plan.write_text("")
    assert main([str(dom), str(TOLL[1]), str(plan)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and str(dom) in err, err


def test_an_unstratifiable_program_is_refused(tmp_path):
    dom = tmp_path / "d.pddl"
    dom.write_text(REACH[0].read_text().replace("(not (reach ?a))", "(not (cut ?a))"))
    with pytest.raises(InputError, match="derived predicate 'cut' depends negatively on itself.*not stratifiable"):
        DomainModel.load(dom)


def test_derived_predicates_are_recomputed_after_every_action():
    task = Task.load(*REACH)
    assert {"(reach n1)", "(cut n4)"} <= task.init and not {"(reach n2)", "(reach n3)", "(cut n2)"} & task.init
    ct = CompiledTask(task)
    plan = [task.parse_action(a) for a in ("(toggle-off n4)", "(toggle-on n2)", "(toggle-on n3)")]
    trace = task.simulate(plan)
    assert trace.ok and task.is_goal(trace.final)
    s = ct.init
    for ga, after in zip(plan, trace.states[1:]):
        s = ct.by_text[str(ga)].apply(s)
        assert ct.decode(s) == after
    assert ct.is_goal(s)
    # closing n2 again: n3 is no longer reached, and cut n3 (open, not reached) holds
    after = task.parse_action("(toggle-off n2)").apply(trace.final)
    assert "(reach n3)" not in after and "(cut n3)" in after and "(reach n2)" not in after
    # derived atoms are never effects
    with pytest.raises(InputError, match="an effect changes the derived predicate 'reach'"):
        DomainModel.parse(REACH[0].read_text().replace("(not (open ?a))", "(and (not (open ?a)) (reach ?a))"))


def test_the_built_in_search_plans_adl_and_derived_tasks():
    from ip_runtime.planning.planner import optimal_plan

    for files in (ROOMS, REACH, TOLL):
        task = Task.load(*files)
        plan = optimal_plan(task)
        trace = task.simulate(plan)
        assert trace.ok and task.is_goal(trace.final), files[0].name
    assert len(optimal_plan(Task.load(*REACH))) == 3


def test_action_costs_are_read_and_reported(tmp_path, capsys):
    plan = tmp_path / "p.plan"
    plan.write_text("(drive a b)\n(rest b)\n(drive b c)\n")
    assert main(["--json", str(TOLL[0]), str(TOLL[1]), str(plan)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["valid"], out["total_cost"], out["cost_kind"]) == (True, 2 + 1 + 3, "action-costs")
    assert main([str(TOLL[0]), str(TOLL[1]), str(plan)]) == 0
    assert "total cost 6 (action costs)" in capsys.readouterr().out
    # a domain without costs: cost = number of actions
    plan.write_text("(pick r1 b1 hall)\n(move r1 hall kitchen)\n(drop r1 b1)\n(sweep r1)\n")
    assert main(["--json", str(ROOMS[0]), str(ROOMS[1]), str(plan)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["total_cost"], out["cost_kind"]) == (4, "unit")
    # and the scorer carries it
    from ip_runtime.scoring import score_episode

    task = Task.load(*TOLL)
    score = score_episode(task, ["(drive a c)", "(drive a b)"], [], [], None, translated=False)
    assert (score.success, score.total_cost) == (False, None)  # the second step does not apply
    score = score_episode(task, ["(drive a b)", "(drive b c)"], [], [], None, translated=False)
    assert (score.success, score.total_cost, score.cost_kind) == (True, 5, "action-costs")


def test_feedback_names_the_failed_part_of_a_complex_precondition():
    task = Task.load(*ROOMS)
    ga = task.parse_action("(move r1 hall attic)")  # no road either way
    assert ga.unsatisfied(task.init) == ["(or (connected hall attic) (connected attic hall))"]
    r = validate_plan(None, task, [ga])
    assert ("none of the branches of (or (connected hall attic) (connected attic hall)) holds "
            "((connected hall attic) or (connected attic hall))") in r.feedback
    assert r.feedback.startswith("Step 1 (move r1 hall attic) is wrong: its precondition is not met: ")
    # (not (= ?from ?to))
    r = validate_plan(None, task, [task.parse_action("(move r1 hall hall)")])
    assert r.steps[0].unsatisfied == ["(not (= hall hall))", "(or (connected hall hall) (connected hall hall))"]
    assert "hall and hall must be different objects, as (not (= hall hall)) requires" in r.feedback
    # a false forall instance, named by its binding
    plan = [task.parse_action(a) for a in ("(pick r1 b1 hall)", "(pick r1 b1 hall)")]
    r = validate_plan(None, task, plan)
    assert r.first_failure == 1
    assert r.steps[1].unsatisfied == ["(forall (?c - ball) (not (carry r1 ?c))) with ?c = b1: (not (carry r1 b1))"]
    assert "(forall (?c - ball) (not (carry r1 ?c))) is false for ?c = b1 ((carry r1 b1) holds but must not)" in r.feedback
    # an exists without a witness
    plan = [task.parse_action(a) for a in ("(paint-all r1 hall)", "(sweep r1)")]
    r = validate_plan(None, task, plan)
    assert r.steps[1].unsatisfied == ["(exists (?x - room) (and (at r1 ?x) (lit ?x)))"]
    assert "no object makes (exists (?x - room) (and (at r1 ?x) (lit ?x))) true" in r.feedback
    # imply: the antecedent holds, the consequent does not
    r = validate_plan(None, task, [task.parse_action("(switch r1 hall)")])
    assert "(lit hall) holds, so (imply (lit hall) (clean hall)) requires its consequent, but (clean hall) does not hold" in r.feedback


def test_goal_feedback_names_the_unmet_condition_of_a_conditional_effect():
    task = Task.load(*ROOMS)
    # the ball is dropped before the move: the move's conditional effect (carry r1 b1) did not fire
    plan = [task.parse_action(a) for a in ("(pick r1 b1 hall)", "(drop r1 b1)", "(move r1 hall kitchen)", "(sweep r1)")]
    r = validate_plan(None, task, plan)
    assert r.valid is False and r.first_failure is None and r.unsatisfied_goals == ["(in b1 kitchen)"]
    assert r.feedback == (
        "The goal is not reached: (in b1 kitchen) should hold at the end of the plan but does not. "
        "Step 3 (move r1 hall kitchen) would have made (in b1 kitchen) true, but its condition (carry r1 b1) "
        "did not hold before it ((carry r1 b1) does not hold).")
    # a false part of the goal formula is described
    plan = [task.parse_action(a) for a in ("(pick r1 b1 hall)", "(move r1 hall kitchen)", "(sweep r1)")]
    r = validate_plan(None, task, plan)
    assert r.unsatisfied_goals == ["(forall (?b - ball) (not (carry r1 ?b))) with ?b = b1: (not (carry r1 b1))"]
    assert "is false for ?b = b1 ((carry r1 b1) holds but must not)" in r.feedback


def test_grounding_prunes_by_static_facts_like_planners():
    task = Task.load(*ROOMS)
    moves = [ga for ga in task.ground_actions if ga.name == "move"]
    # (not (= ?from ?to)) is decided at grounding, and so is the or over the static roads (connected)
    assert sorted(ga.args[1:] for ga in moves) == [("attic", "kitchen"), ("hall", "kitchen"), ("kitchen", "attic"),
                                                   ("kitchen", "hall")]
    assert all(ga.pre is None for ga in moves)  # what is left is a conjunction of literals
    paints = [ga for ga in task.ground_actions if ga.name == "paint-all"]
    assert [ga.args for ga in paints] == [("r1", "hall")]  # (= ?x hall)
    # a pruned action is still grounded on demand, with its reason
    ga = task.parse_action("(paint-all r1 kitchen)")
    assert ga.unsatisfied(frozenset({"(at r1 kitchen)"})) == ["(= kitchen hall)"]


def test_problem_model_reads_costs_metric_and_goal_formula():
    p = ProblemModel.load(TOLL[1])
    assert p.numeric == {"(toll a b)": 2, "(toll b c)": 3, "(toll a c)": 7, "(total-cost)": 0}
    assert p.metric is not None and "total-cost" in p.metric
    q = ProblemModel.load(ROOMS[1])
    assert q.goal_pos == ("(in b1 kitchen)",) and q.goal_rest is not None
    task = Task.load(*ROOMS)
    assert task.goal_list()[0] == "(in b1 kitchen)" and any(g.startswith("(forall") for g in task.goal_list())


def test_actions_without_precondition_or_effect_and_sections_in_any_order(tmp_path, caplog):
    """PDDL allows an action without :precondition (or with "()") or without :effect, and planners read
    the declarations in any order; pddl 0.5.1 fails on the first and refuses the second."""
    dom = tmp_path / "d.pddl"
    dom.write_text("(define (domain o)\n (:requirements :strips :typing)\n (:predicates (p ?x - t) (q) (r))\n"
                   " (:types t)\n (:constants c - t)\n"
                   " (:action a :parameters (?x - t) :precondition () :effect (p ?x))\n"
                   " (:action b :parameters () :effect (q))\n (:action nothing :parameters () :precondition (q)))")
    prob = tmp_path / "p.pddl"
    prob.write_text("(define (problem o1) (:domain o) (:objects d - t) (:init) (:goal (and (p c) (q))))")
    with caplog.at_level(logging.WARNING, logger="ip_runtime.sim.model"):
        task = Task.load(dom, prob)
    [line] = [r.getMessage() for r in caplog.records]
    assert "sections in a non-standard order (:requirements :predicates :types :constants)" in line
    plan = [task.parse_action(a) for a in ("(a c)", "(b)", "(nothing)")]
    trace = task.simulate(plan)
    assert trace.ok and task.is_goal(trace.final) and trace.states[3] == trace.states[2]
    assert task.parse_action("(nothing)").unsatisfied(task.init) == ["(q)"]


def test_nested_universal_and_conditional_effects_read_the_state_before_the_action():
    """forall in forall with when inside (unified-planning does not read nested forall effects: checked by
    hand): every condition is evaluated before the action, then deletes, then adds."""
    dom = DomainModel.parse(
        "(define (domain flip) (:requirements :strips :typing :conditional-effects) (:types n)"
        " (:predicates (edge ?a ?b - n) (mark ?a - n))"
        " (:action flip :parameters ()"
        "  :effect (forall (?a - n) (forall (?b - n) (and (when (edge ?a ?b) (and (not (edge ?a ?b)) (edge ?b ?a)))"
        "                                                 (when (edge ?b ?a) (mark ?a)))))))", source="flip.pddl")
    prob = ProblemModel.parse("(define (problem f) (:domain flip) (:objects x y z - n)"
                              " (:init (edge x y) (edge y z)) (:goal (mark x)))", source="f.pddl")
    task = Task(dom, prob)
    ga = task.parse_action("(flip)")
    after = ga.apply(task.init)
    # edges reversed (an edge both deleted as (a b) and added as its reverse by another instance is added)
    assert after == {"(edge y x)", "(edge z y)", "(mark y)", "(mark z)"}
    ct = CompiledTask(task)
    assert ct.decode(ct.by_text["(flip)"].apply(ct.init)) == after


def test_translation_ok_reads_goal_formulas_and_derived_atoms():
    from ip_runtime.scoring import score_episode

    task = Task.load(*ROOMS)
    good = {"init": sorted(task.init), "goal": task.goal_list()}
    assert score_episode(task, [], [], [], good).translation_ok is True
    assert score_episode(task, [], [], [], {**good, "goal": task.goal_list()[:-1]}).translation_ok is False
    reach = Task.load(*REACH)
    basic = sorted(reach.problem.init)  # without the derived atoms: they follow from the others
    for init in (basic, sorted(reach.init)):
        assert score_episode(reach, [], [], [], {"init": init, "goal": reach.goal_list()}).translation_ok is True
    assert score_episode(reach, [], [], [], {"init": basic[1:], "goal": reach.goal_list()}).translation_ok is False
