"""Requirements that include others are read as the PDDL definition says (issue 21, item 5).

``:adl`` is ``:strips :typing :disjunctive-preconditions :equality :quantified-preconditions
:conditional-effects``; ``:quantified-preconditions`` is ``:existential-preconditions
:universal-preconditions``; ``:fluents`` is ``:numeric-fluents :object-fluents`` (PDDL 3.1). `pddl` 0.5.1
refused a type hierarchy under ``:adl`` alone ("typing requirement is not specified, but types are used"),
so every plan of three published IPC domains was refused: IPC-2000 Miconic-10 full ADL, IPC-2018 CALDERA
(split) and IPC-2023 Labyrinth, shipped unedited in ``tests/data/ipc`` (their SOURCE.md files). Fast Downward
and unified-planning read all three; so does the simulator now, and the verdicts agree."""

from __future__ import annotations

import json
import logging
import subprocess
import sys

import pytest
from ipc_data import IPC, mutations, plan_lines, plans, up_env, up_problem, up_reader

from ip_runtime.planning.fast_downward import fd_available, fd_plan
from ip_runtime.sim.model import DomainModel, Task
from ip_runtime.sim.parse import implied

IP_VALIDATE = [sys.executable, "-m", "ip_runtime.cli.validate"]
PUBLISHED = ["miconic-full-adl", "caldera-split", "labyrinth"]


def test_implied_requirements_are_the_pddl_definition():
    assert implied({":adl"}) == {
        ":adl", ":strips", ":typing", ":disjunctive-preconditions", ":equality", ":quantified-preconditions",
        ":existential-preconditions", ":universal-preconditions", ":conditional-effects"}
    assert implied({":quantified-preconditions"}) == {
        ":quantified-preconditions", ":existential-preconditions", ":universal-preconditions"}
    assert implied({":fluents"}) == {":fluents", ":numeric-fluents", ":object-fluents"}
    assert implied({":strips", ":typing"}) == {":strips", ":typing"}


HIERARCHY = """(define (domain vehicles) (:requirements {req})
 (:types car bike - vehicle vehicle place)
 (:predicates (at ?v - vehicle ?p - place) (free ?p - place))
 (:action go :parameters (?v - vehicle ?a ?b - place)
  :precondition (and (at ?v ?a) (not (= ?a ?b)) (or (free ?b) (exists (?c - car) (at ?c ?b)))
                     (forall (?w - bike) (not (at ?w ?b))))
  :effect (and (not (at ?v ?a)) (at ?v ?b) (forall (?p - place) (when (free ?p) (not (free ?p)))))))"""
SPELLED = (":strips :typing :disjunctive-preconditions :equality :existential-preconditions "
           ":universal-preconditions :conditional-effects")


def test_adl_alone_reads_a_type_hierarchy_as_its_spelled_out_requirements_do(caplog):
    with caplog.at_level(logging.WARNING):
        adl = DomainModel.parse(HIERARCHY.format(req=":adl"), source="adl.pddl")
        spelled = DomainModel.parse(HIERARCHY.format(req=SPELLED), source="spelled.pddl")
    assert not caplog.records, [r.getMessage() for r in caplog.records]  # a correct file: no warning
    assert adl.types == spelled.types == {"bike": "vehicle", "car": "vehicle", "place": None, "vehicle": None}
    assert adl.schemas == spelled.schemas and adl.predicates == spelled.predicates


def test_quantified_preconditions_include_exists_and_forall(caplog):
    text = HIERARCHY.format(req=":typing :negative-preconditions :disjunctive-preconditions :equality "
                                ":quantified-preconditions :conditional-effects")
    with caplog.at_level(logging.WARNING):
        DomainModel.parse(text, source="quantified.pddl")
    assert not caplog.records, [r.getMessage() for r in caplog.records]


@pytest.mark.parametrize("name", PUBLISHED)
def test_a_published_adl_domain_is_read_and_its_plan_validates(name, tmp_path):
    folder = IPC / name
    (problem, plan), = plans(folder)
    domain = folder / "domain.pddl"
    text = domain.read_text(encoding="utf-8").lower()
    assert ":adl" in text and ":typing" not in text  # the case: :adl alone ...
    task = Task.load(domain, problem)
    assert any(p is not None for p in task.domain.types.values())  # ... with a type hierarchy
    lines = plan_lines(plan)
    trace = task.simulate([task.parse_action(a) for a in lines])
    assert trace.ok and task.is_goal(trace.final)
    up = up_problem(domain, problem)
    assert not isinstance(up, Exception), up  # unified-planning reads both files
    for kind, variant in [("fd", lines), *mutations(lines)]:
        plan_file = tmp_path / f"{kind}.plan"
        plan_file.write_text("".join(f"{a}\n" for a in variant), encoding="utf-8")
        proc = subprocess.run([*IP_VALIDATE, str(domain), str(problem), str(plan_file), "--json"],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode in (0, 1), proc.stderr  # a verdict, never a refusal
        ours = json.loads(proc.stdout)["valid"]
        assert ours == (proc.returncode == 0) == _up_valid(up, variant), (kind, proc.stdout)
    assert json.loads(subprocess.run([*IP_VALIDATE, str(domain), str(problem), str(plan), "--json"],
                                     capture_output=True, text=True, timeout=120).stdout)["valid"] is True


@pytest.mark.skipif(not fd_available(), reason="Fast Downward (up-fast-downward) is not installed")
@pytest.mark.parametrize("name", PUBLISHED)
def test_fast_downward_plans_them_and_the_simulator_agrees(name):
    folder = IPC / name
    (problem, _), = plans(folder)
    domain = folder / "domain.pddl"
    result = fd_plan(domain.read_text(encoding="utf-8"), problem.read_text(encoding="utf-8"), time_limit_s=120)
    assert result.status == "solved", result
    task = Task.load(domain, problem)
    trace = task.simulate([task.parse_action(a) for a in result.plan])
    assert trace.ok and task.is_goal(trace.final)
    if result.cost is not None and task.has_costs:
        assert task.plan_cost([task.parse_action(a) for a in result.plan])[0] == result.cost


def _up_valid(problem, lines: list[str]) -> bool:
    from unified_planning.engines import ValidationResultStatus
    from unified_planning.shortcuts import PlanValidator

    up_env()
    plan = up_reader().parse_plan_string(problem, "\n".join(lines) + "\n")
    with PlanValidator(name="sequential_plan_validator") as v:
        return v.validate(problem, plan).status == ValidationResultStatus.VALID
