"""Bring your own domain: IPC domains shipped as data only (tests/data/ipc), run with every method.

logistics (IPC-2000 typed: six types in a hierarchy, upper-case action names, an upper-case problem file)
and tyreworld (tools as domain constants, named objects such as ``the-hub1``, an irreversible action)
are folders holding only domain.pddl, problem files and a domain.yaml of a few lines. Objects come from
the problem files, the inverse map is derived from the PDDL (and checked against the hand-written maps
of blocksworld and gripper), task texts are the ``.txt``/``.nl`` files or a generic rendering, demos
are built by the simulator.
"""

from __future__ import annotations

import logging
import os
import shutil
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import pytest
import yaml
from sim_helpers import up_problem, up_verdict

from ip_runtime.domains import DOMAINS_DIR, load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.generators import generate, read_problem_set
from ip_runtime.planning.planner import default_planner
from ip_runtime.records.episode import read_jsonl
from ip_runtime.run.job import run
from ip_runtime.sim.checks import check_inverse_map, require_inverse_map, sample_states
from ip_runtime.sim.model import ProblemModel
from pipelines.demos import load_demos
from support.configs import METHODS, PAPER_METHODS, composed
from support.scripted import oracle_factory

DATA = Path(__file__).resolve().parent / "data" / "ipc"
BIN = Path(sys.executable).parent


def copy(tmp_path: Path, name: str, src: Path | None = None) -> Path:
    dst = tmp_path / name
    shutil.copytree(src or DATA / name, dst)
    return dst


# ------------------------------------------------------------------------------------------- loading
def test_a_few_lines_of_yaml_and_the_problem_files(tmp_path):
    folder = copy(tmp_path, "logistics")
    assert (folder / "domain.yaml").read_text().count("\n") <= 3
    d = load_domain(folder)
    assert d.name == "logistics" and d.spec.generator is None and d.spec.objects == {}
    assert sorted(d.model.schemas) == ["drive-truck", "fly-airplane", "load-airplane", "load-truck",
                                       "unload-airplane", "unload-truck"]
    problems = read_problem_set(d, folder)
    assert [p.problem_id for p in problems] == ["prob01", "prob02", "PROB03"]
    p1, p2, p3 = problems
    assert p1.text.startswith("Package obj11 waits at pos1")  # prob01.nl, as is
    assert p2.text.startswith("The objects are apn1 (airplane), apt1, apt2 (airport)")  # the generic rendering
    assert "(at obj21 pos2)." in p2.text and p2.text.endswith("Your goal is: (at obj11 apt2) and (at obj21 apt2).")
    assert p3.goal_pos == ("(at obj21 pos1)",) and p3.n == 10  # upper case read as PDDL reads it; n = objects
    for p in problems:
        assert p.plan and up_verdict(up_problem(d, p.pddl), list(p.plan)) == (True, None)
    assert [len(p.plan) for p in problems] == [3, 7, 9]


def test_a_folder_with_only_domain_pddl(tmp_path):
    folder = copy(tmp_path, "logistics")
    (folder / "domain.yaml").unlink()
    d = load_domain(folder)
    assert d.name == "logistics" and len(read_problem_set(d, folder)) == 3


def test_templates_for_some_predicates(tmp_path):
    folder = copy(tmp_path, "tyreworld")
    d = load_domain(folder)
    p1 = read_problem_set(d, folder)[0]
    assert "The jack is in the boot." in p1.text and "(unlocked boot)." in p1.text
    assert p1.text.endswith("Your goal is: r1 is inflated.")


# --------------------------------------------------------------------------------------- inverse map
def _without_inverse(tmp_path: Path, name: str) -> Path:
    dst = copy(tmp_path, name, DOMAINS_DIR / name)
    raw = yaml.safe_load((dst / "domain.yaml").read_text())
    raw.pop("inverse")
    raw.pop("virtual_actions", None)
    raw["name"] = raw["name"]
    (dst / "domain.yaml").write_text(yaml.safe_dump(raw, sort_keys=False))
    return dst


@pytest.mark.parametrize("name", ["blocksworld", "gripper", "ballmoving"])
def test_derived_inverse_map_equals_the_hand_written_one(tmp_path, name):
    hand = load_domain(name)
    derived = load_domain(_without_inverse(tmp_path, name))
    assert derived.needs_derivation
    task = generate(derived, 3, 1, seed=0)[0].task(derived)  # the first task derives the map
    assert not derived.needs_derivation
    assert derived.inverse_map == hand.inverse_map
    assert {e.kind for e in derived.inverse_entries.values()} == {"derived"}
    assert all(e.checked > 0 for e in derived.inverse_entries.values())
    assert check_inverse_map(derived, task, sample_states(task, walks=20, length=30, seed=3)) == []


def test_irreversible_actions_get_exact_virtual_inverses(tmp_path):
    # cooking: pick sets (picked ?i) for good and add has no physical inverse; putdown cannot be undone by
    # pick, which requires (not (picked ?i)). The hand-written map uses three virtual actions too.
    d = load_domain(_without_inverse(tmp_path, "cooking"))
    task = generate(d, 2, 1, seed=0)[0].task(d)
    kinds = {n: (e.kind, e.action, e.exact) for n, e in d.inverse_entries.items()}
    assert kinds == {"add": ("virtual", "undo-add", True), "pick": ("virtual", "undo-pick", True),
                     "putdown": ("virtual", "undo-putdown", True)}
    undo = d.virtual["undo-pick"]
    assert undo.virtual and undo.pre_pos == (("holding", ("?i",)), ("picked", ("?i",)))
    assert set(undo.delete) == {("holding", ("?i",)), ("picked", ("?i",))} and undo.add == (("arm-empty", ()),)
    require_inverse_map(d, task)
    assert check_inverse_map(d, task, sample_states(task, walks=20, length=30, seed=4)) == []


def test_logistics_and_tyreworld_maps(tmp_path):
    lg = load_domain(copy(tmp_path, "logistics"))
    read_problem_set(lg, lg.folder)
    assert {n: (e.action, e.args) for n, e in lg.inverse_entries.items()} == {
        "drive-truck": ("drive-truck", (0, 2, 1, 3)), "fly-airplane": ("fly-airplane", (0, 2, 1)),
        "load-airplane": ("unload-airplane", (0, 1, 2)), "load-truck": ("unload-truck", (0, 1, 2)),
        "unload-airplane": ("load-airplane", (0, 1, 2)), "unload-truck": ("load-truck", (0, 1, 2))}
    ty = load_domain(copy(tmp_path, "tyreworld"))
    problems = read_problem_set(ty, ty.folder)
    m = {n: (e.kind, e.action) for n, e in ty.inverse_entries.items()}
    assert m["inflate"] == ("virtual", "undo-inflate")
    assert m["open"] == ("derived", "close") and m["close"] == ("derived", "open")
    assert m["jack-up"] == ("derived", "jack-down") and m["undo"] == ("derived", "do-up")
    assert m["remove-wheel"] == ("derived", "put-on-wheel") and m["fetch"] == ("derived", "put-away")
    for p in problems:
        require_inverse_map(ty, p.task(ty))
    assert any("virtual action used only for checking" in line for line in ty.inverse_descriptions())


def test_inverse_map_command_prints_yaml_that_loads(tmp_path):
    folder = copy(tmp_path, "tyreworld")
    out = subprocess.run([str(BIN / "ip-validate"), "--inverse-map", str(folder)], capture_output=True, text=True,
                         timeout=600, env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)})
    assert out.returncode == 0, out.stderr
    assert "inflate: {action: undo-inflate, args: [0]}  # no action undoes it: virtual" in out.stdout
    assert "open: {action: close, args: [0]}  # derived, checked on" in out.stdout
    # pasted into domain.yaml, the map is a hand-written one that loads and holds
    spec = yaml.safe_load((folder / "domain.yaml").read_text())
    spec.update(yaml.safe_load(out.stdout))
    (folder / "domain.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    d = load_domain(folder)
    assert not d.needs_derivation and {e.kind for e in d.inverse_entries.values()} == {"given"}
    for p in read_problem_set(d, folder):
        require_inverse_map(d, p.task(d))


def test_inverse_map_command_without_problems(tmp_path, capsys):
    from ip_runtime.cli.validate import main

    folder = tmp_path / "lonely"
    folder.mkdir()
    shutil.copy(DATA / "logistics" / "domain.pddl", folder / "domain.pddl")
    assert main(["--inverse-map", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no problem to sample states from" in err
    assert main(["--inverse-map", str(folder), str(DATA / "logistics" / "prob02.pddl")]) == 0
    assert "load-truck: {action: unload-truck, args: [0, 1, 2]}" in capsys.readouterr().out


# ---------------------------------------------------------------------------------------------- demos
@pytest.mark.parametrize("name", ["logistics", "tyreworld"])
def test_demos_built_by_the_simulator(tmp_path, name):
    from signatures.steps import SIGNATURES

    d = load_domain(copy(tmp_path, name))
    problems = read_problem_set(d, d.folder)
    assert d.builds_demos
    demos = load_demos(d, "default", max_demos=1, problems=problems)
    assert set(SIGNATURES) - set(demos) <= {"replan_whole"}
    for step, examples in demos.items():
        assert set(examples[0].keys()) <= set(SIGNATURES[step].fields), step
    from ip_runtime.planning.demos import build_demos

    raw = build_demos(d, problems)
    t = raw["translate"][0]
    for p in problems:  # never an evaluation problem
        assert (sorted(p.init), list(p.goal_pos)) != (t["init"], t["goal"])
    task = problems[0].task(d)
    s = frozenset(raw["plan_whole"][0]["current_state"])
    for st in raw["plan_whole"][0]["plan"]:
        a = task.parse_action(st["action"])
        assert a.applicable(s)
        s = a.apply(s)
        assert sorted(s) == st["state"]
    assert set(raw["plan_whole"][0]["plan"][-1]["state"]) >= set(t["goal"])
    inv = raw["invert_action"][0]
    assert str(d.inverse(task.parse_action(inv["action"]))) == inv["inverse_action"]
    v = raw["verdict"][0]
    assert v["feasible"] is False and v["difference"] and not task.parse_action(v["action"]).applicable(
        frozenset(v["current_state"]))
    assert load_demos(d, "none", problems=problems) == {}


# ---------------------------------------------------------------------------------- reference plans
def test_reference_plans_only_where_cheap(tmp_path, caplog):
    folder = copy(tmp_path, "logistics")
    (folder / "domain.yaml").write_text("name: logistics\nreference_search: 2\n")
    d = load_domain(folder)
    builtin = default_planner().model_copy(update={"kind": "builtin"})  # no Fast Downward to take over
    with caplog.at_level(logging.WARNING):
        problems = read_problem_set(d, folder, planner=builtin)
    assert [p.plan is None for p in problems] == [True, True, True]
    assert [p.steps_hint for p in problems] == [p.length_hint for p in problems]
    assert all(2 <= p.length_hint <= 12 for p in problems)
    notes = [r.getMessage() for r in caplog.records if "no reference plan" in r.getMessage()]
    assert len(notes) == 3 and all("\n" not in n for n in notes) and "exceeded 2 expansions" in notes[0]
    # a given .plan is used as is
    (folder / "prob02.plan").write_text("0: (LOAD-TRUCK obj11 tru1 apt1) [1]\n; cost = 1 (unit cost)\n")
    assert read_problem_set(d, folder, planner=builtin)[1].plan == ("(load-truck obj11 tru1 apt1)",)
    assert read_problem_set(d, folder, planner=builtin)[1].planner == "given"


# ------------------------------------------------------------------------------------------ generator
def test_random_walk_generator(tmp_path):
    folder = copy(tmp_path, "logistics")
    (folder / "domain.yaml").write_text(
        "name: logistics\ngenerator: {kind: random_walk, init_problem: prob02.pddl, start_walk: 2, "
        "min_length: 3, max_length: 8, max_goal: 2}\n")
    d = load_domain(folder)
    problems = generate(d, 2, 6, seed=0)
    assert len({(p.init, p.goal_pos) for p in problems}) == 6
    again = generate(d, 2, 6, seed=0)
    assert [p.pddl for p in problems] == [p.pddl for p in again]
    for p in problems:
        task = p.task(d)
        assert 1 <= len(p.goal_pos) <= 2 and not task.is_goal(task.init)
        assert set(task.problem.objects) == set(ProblemModel.load(folder / "prob02.pddl").objects)
        assert up_verdict(up_problem(d, p.pddl), list(p.plan)) == (True, None)
    # without a generator: a one-line error naming the key
    with pytest.raises(InputError, match="generator: domain tyreworld has no generator"):
        generate(load_domain(copy(tmp_path, "tyreworld")), 2, 1, seed=0)


def test_random_walk_from_atoms_over_numbered_objects(tmp_path):
    dst = copy(tmp_path, "gripper2", DOMAINS_DIR / "gripper")
    raw = yaml.safe_load((dst / "domain.yaml").read_text())
    raw["generator"] = {"kind": "random_walk", "init": ["(robot-at robot1 room1)", "(at ball1 room1)",
                                                         "(at ball2 room2)", "(at ball3 room1)"],
                        "min_length": 2, "max_length": 5}
    (dst / "domain.yaml").write_text(yaml.safe_dump(raw, sort_keys=False))
    d = load_domain(dst)
    for p in generate(d, 3, 4, seed=1):
        assert {"(free left)", "(free right)"} <= set(p.init) and p.plan


# --------------------------------------------------------------------------------- every method, run
@pytest.mark.parametrize("name, methods", [("logistics", METHODS), ("tyreworld", PAPER_METHODS)])
def test_every_method_runs_the_foreign_domain(tmp_path, name, methods):
    assert len(METHODS) >= 9
    folder = copy(tmp_path, name)
    d = load_domain(folder)
    problems = read_problem_set(d, folder)[:2]
    keep = tmp_path / "set"
    keep.mkdir()
    for p in problems:
        src = next(folder.glob(f"{p.problem_id}.*"))
        for f in folder.glob(f"{p.problem_id}.*"):
            shutil.copy(f, keep / f.name)
        assert src
    for method in methods:
        run_dir = tmp_path / f"run-{method}"
        cfg = composed([f"domain.path={folder}", f"problems={keep}", f"method={method}", "progress=false",
                        f"run_dir={run_dir}", "cache=false"])
        summary = run(cfg, lm_factory=oracle_factory(d, problems))
        records = list(read_jsonl(run_dir / "episodes.jsonl"))
        assert summary.planned == len(problems) == len(records)
        for r in records:
            assert r["domain"] == name and r["error"] is None, (method, r["error"])
            assert r["success"], (method, r["problem_id"], r["plan"])
            assert r["reference_plan_length"] == len(next(p for p in problems if p.problem_id == r["problem_id"]).plan)
            assert r["n"] == len(ProblemModel.load(next(keep.glob(f"{r['problem_id']}.*pddl"))).objects)


def test_a_run_without_reference_plans(tmp_path):
    folder = copy(tmp_path, "tyreworld")
    (folder / "domain.yaml").write_text((folder / "domain.yaml").read_text() + "reference_search: 1\n")
    d = load_domain(folder)
    problems = read_problem_set(d, folder)[:1]
    keep = tmp_path / "set"
    keep.mkdir()
    shutil.copy(folder / "p01.pddl", keep / "p01.pddl")
    cfg = composed([f"domain.path={folder}", f"problems={keep}", "method=external_validator", "progress=false",
                    f"run_dir={tmp_path / 'run'}", "cache=false", "planner.kind=builtin"])
    run(cfg, lm_factory=oracle_factory(d, problems))
    (r,) = read_jsonl(tmp_path / "run" / "episodes.jsonl")
    assert r["reference_plan_length"] is None and r["success"]
    assert not (tmp_path / "run" / "problems" / "p01.plan").exists()


def test_negative_preconditions_and_constants_in_a_foreign_domain(tmp_path, caplog):
    folder = tmp_path / "lamps"
    folder.mkdir()
    (folder / "domain.pddl").write_text("""
(define (domain Lamps)
  (:requirements :strips :typing :negative-preconditions)
  (:types lamp)
  (:constants master - lamp)
  (:predicates (on ?l - lamp) (broken ?l - lamp))
  (:action switch-on :parameters (?l - lamp)
    :precondition (and (not (on ?l)) (not (broken ?l)) (on master)) :effect (on ?l))
  (:action switch-off :parameters (?l - lamp) :precondition (on ?l) :effect (not (on ?l)))
  (:action smash :parameters (?l - lamp) :precondition (not (broken ?l)) :effect (and (broken ?l) (not (on ?l)))))
""")
    (folder / "domain.yaml").write_text("name: lamps\n")
    (folder / "a.pddl").write_text("(define (problem a) (:domain LAMPS) (:objects x y - lamp)"
                                   " (:init (on master)) (:goal (and (on x) (not (on master)) (broken y))))")
    d = load_domain(folder)
    (p,) = read_problem_set(d, folder)
    assert p.plan and len(p.plan) == 3
    kinds = {n: (e.kind, e.action, e.exact) for n, e in d.inverse_entries.items()}
    assert kinds["switch-on"] == ("derived", "switch-off", True)
    # switch-on needs (on master), so switching master off cannot be undone by it: a virtual inverse
    assert kinds["switch-off"] == ("virtual", "undo-switch-off", True)
    # smash deletes (on ?l) without requiring it: it has no inverse (tests/test_inverse.py), said with why
    assert kinds["smash"] == ("none", "", False)
    assert d.no_inverse("smash").startswith("smash deletes (on ?l) without requiring it")
    with caplog.at_level(logging.WARNING):
        require_inverse_map(d, p.task(d))  # an action without inverse is no error: the method's fallback judges it
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]
    # a hand-written inverse that does not undo is still an error
    (folder / "domain.yaml").write_text("name: lamps\ninverse:\n  switch-off: {action: switch-on, args: [0]}\n")
    from ip_runtime.domains import _load

    _load.cache_clear()
    d2 = load_domain(folder)
    with pytest.raises(InputError, match="inverse.switch-off: does not undo the action"):
        require_inverse_map(d2, d2.task(ProblemModel.load(folder / "a.pddl")))
