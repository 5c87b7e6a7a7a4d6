"""A new domain is data: gripper (IPC-1998) end to end, and a renamed copy used by path, unregistered.

Nothing here is gripper-specific Python: the domain is domains/gripper/ plus conf/domain/gripper.yaml,
and a copy in a temporary folder works through ``domain.path=`` and ``ip-generate domain=<path>``.
Broken copies (an action without an inverse, an inverse that does not undo) fail with one line naming
the file and the key.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import pytest
import yaml
from sim_helpers import up_problem, up_verdict

from ip_runtime.cli.run import CONF_DIR
from ip_runtime.cli.validate import main as validate_main
from ip_runtime.domains import DOMAINS_DIR, available_domains, load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.validation.external import check_rules, validate_plan
from ip_runtime.planning.generators import generate, read_problem_set
from ip_runtime.records.episode import EpisodeRecord, read_jsonl
from ip_runtime.run.job import run
from ip_runtime.sim.model import ProblemModel
from ip_runtime.sim.checks import check_inverse_map, require_inverse_map, sample_states
from support.configs import PAPER_METHODS, composed
from support.scripted import oracle_factory

BIN = Path(sys.executable).parent
ENV = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}


def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / args[0]), *args[1:]], capture_output=True, text=True, timeout=600, env=ENV,
                          cwd=cwd)


def copy_domain(tmp_path: Path, new_name: str, edit=None) -> Path:
    """domains/gripper copied to ``tmp_path/new_name`` and renamed there (PDDL and yaml); ``edit(raw)`` changes the yaml."""
    dst = tmp_path / new_name
    shutil.copytree(DOMAINS_DIR / "gripper", dst)
    pddl = dst / "domain.pddl"
    pddl.write_text(pddl.read_text().replace("(define (domain gripper)", f"(define (domain {new_name})"))
    spec = dst / "domain.yaml"
    raw = yaml.safe_load(spec.read_text())
    raw["name"] = new_name
    if edit:
        edit(raw)
    spec.write_text(yaml.safe_dump(raw, sort_keys=False))
    return dst


# ------------------------------------------------------------------------------------------------ files
def test_gripper_loads_with_its_constants_and_rules():
    d = load_domain("gripper")
    assert "gripper" in available_domains() and (CONF_DIR / "domain" / "gripper.yaml").is_file()
    assert d.spec.version == 1 and d.model.constants == {"robot1": "robot", "left": "gripper", "right": "gripper"}
    assert d.object_names(3) == {"room": ["room1", "room2"], "ball": ["ball1", "ball2", "ball3"]}
    assert {s.name: s.arity for s in d.model.schemas.values()} == {"move": 2, "pick": 3, "drop": 3}
    assert d.init_atoms() == ["(free left)", "(free right)"] and not d.virtual
    check_rules(d)


def test_gripper_pddl_parses_with_pddl_and_unified_planning():
    from pddl import parse_domain
    from unified_planning.io import PDDLReader

    d = load_domain("gripper")
    theirs = parse_domain(d.pddl_path)
    assert str(theirs.name) == "gripper"
    assert {str(a.name): len(a.parameters) for a in theirs.actions} == {"move": 2, "pick": 3, "drop": 3}
    up_dom = PDDLReader().parse_problem(str(d.pddl_path))
    assert sorted(a.name for a in up_dom.actions) == ["drop", "move", "pick"]
    up = up_problem(d, generate(d, 3, 1, seed=0)[0].pddl)
    assert len(up.goals) >= 1 and {o.name for o in up.all_objects} >= {"robot1", "left", "right", "ball3"}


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


def test_task_text_reads_like_the_other_domains():
    p = generate(load_domain("gripper"), 3, 1, seed=0)[0]
    assert p.text.startswith("I have 3 balls within 2 rooms and a robot with two grippers, left and right.")
    assert "The left gripper is empty. The right gripper is empty. Robot is in room" in p.text
    assert "Your goal is to move the balls to specific rooms: ball1 in room" in p.text


# ----------------------------------------------------------------------------------- generate, validate
@pytest.mark.parametrize("n", [3, 4])
def test_ip_generate_gives_solvable_distinct_nontrivial_problems(n, tmp_path, capsys):
    out = tmp_path / f"g{n}"
    p = cli("ip-generate", "domain=gripper", f"n={n}", "count=20", "seed=0", f"out={out}")
    assert p.returncode == 0, p.stderr
    assert f"gripper n={n}: 20 problems" in p.stdout
    d = load_domain("gripper")
    problems = read_problem_set(d, out)
    assert len(problems) == 20
    assert len({(frozenset(q.init), q.goal_pos) for q in problems}) == 20, "problems are distinct"
    for q in problems:
        task = q.task(d)
        assert not task.is_goal(task.init) and len(q.plan) >= 3, "non-trivial"
        assert sum(a.startswith("(free ") for a in q.init) == 2 and sum(a.startswith("(robot-at ") for a in q.init) == 1
        assert validate_main([str(out / "domain.pddl"), str(out / f"{q.problem_id}.pddl"),
                              str(out / f"{q.problem_id}.plan")]) == 0
    assert capsys.readouterr().out.count("valid") == 20
    # an independent reader agrees that the reference plans solve their problems
    for q in problems[:3]:
        assert up_verdict(up_problem(d, q.pddl), list(q.plan)) == (True, None)


def test_external_validator_messages():
    d = load_domain("gripper")
    init = ["(free left)", "(free right)", "(robot-at robot1 room1)", "(at ball1 room1)", "(at ball2 room2)"]
    task = d.task(ProblemModel.parse(d.problem_pddl("t", 2, init, ["(at ball1 room2)", "(at ball2 room1)"])))

    def feedback(*plan: str) -> str:
        return validate_plan(d, task, [task.parse_action(a) for a in plan]).feedback

    assert "the left gripper is already holding ball1" in feedback("(pick ball1 room1 left)", "(move room1 room2)",
                                                                    "(pick ball2 room2 left)")
    assert "the robot is in room1, not in room2. Move it first with (move room1 room2)" in feedback("(pick ball2 room2 left)")
    assert "ball2 is in room2, not in room1" in feedback("(pick ball2 room1 left)")
    assert "ball1 is already held by the left gripper" in feedback("(pick ball1 room1 left)", "(pick ball1 room1 right)")
    assert "the right gripper is empty, it is not holding ball1" in feedback("(drop ball1 room1 right)")
    assert "ball1 is held by the left gripper, not the right gripper" in feedback("(pick ball1 room1 left)",
                                                                                  "(drop ball1 room1 right)")
    assert "the robot is in room1, not in room2" in feedback("(move room2 room1)")
    assert feedback("(pick ball1 room1 left)") == "The goal is not reached: ball1 should be in room2."
    assert validate_plan(d, task, [task.parse_action(a) for a in (
        "(pick ball1 room1 left)", "(move room1 room2)", "(pick ball2 room2 right)", "(drop ball1 room2 left)",
        "(move room2 room1)", "(drop ball2 room1 right)")]).valid


# ---------------------------------------------------------------------------------------------- ip-run
@pytest.mark.parametrize("method", PAPER_METHODS)
def test_every_method_runs_gripper_end_to_end(method, tmp_path):
    cfg = composed(["domain=gripper", f"method={method}", "count=1", f"run_dir={tmp_path}"])
    summary = run(cfg, lm_factory=oracle_factory("gripper"))
    (rec,) = list(read_jsonl(tmp_path / "episodes.jsonl"))
    EpisodeRecord.model_validate(rec)
    assert rec["domain"] == "gripper" and rec["method"] == method and rec["error"] is None
    assert rec["success"] is True and rec["lm_calls"] > 0 and rec["plan"]
    assert summary.rows[0].success_rate == 1.0
    assert (tmp_path / "transcripts.jsonl").stat().st_size > 0 and (tmp_path / "summary.json").is_file()
    assert (tmp_path / rec["problem_file"]).is_file()


# ------------------------------------------------------------------------------ a domain by path only
def test_a_renamed_copy_works_by_path_without_registration(tmp_path):
    folder = copy_domain(tmp_path, "mygripper")
    assert "mygripper" not in available_domains() and not (CONF_DIR / "domain" / "mygripper.yaml").exists()
    out = tmp_path / "set"
    p = cli("ip-generate", f"domain={folder}", "n=3", "count=3", f"out={out}")
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("mygripper n=3: 3 problems")
    v = cli("ip-validate", str(folder), str(out / "p01.pddl"), str(out / "p01.plan"))
    assert v.returncode == 0, v.stderr
    run_dir = tmp_path / "run"
    cfg = composed([f"domain.path={folder}", "method=inverse_prompt", "count=1", f"run_dir={run_dir}"])
    run(cfg, lm_factory=oracle_factory(folder))
    (rec,) = list(read_jsonl(run_dir / "episodes.jsonl"))
    assert rec["domain"] == "mygripper" and rec["success"] is True and rec["error"] is None
    assert "(define (domain mygripper)" in (run_dir / rec["domain_file"]).read_text()


def test_an_action_without_inverse_gets_a_derived_one(tmp_path):
    # an action left out of `inverse:` is derived from the PDDL (it used to be a missing key)
    folder = copy_domain(tmp_path, "noinverse", lambda raw: raw["inverse"].pop("drop"))
    d = load_domain(folder)
    assert d.needs_derivation and "drop" not in d.inverse_entries
    p = cli("ip-generate", f"domain={folder}", "count=1", f"out={tmp_path / 'o'}")
    assert p.returncode == 0, p.stderr
    task = d.load_task(tmp_path / "o" / "p01.pddl")
    assert d.inverse_entries["drop"].kind == "derived" and d.inverse_entries["move"].kind == "given"
    assert str(d.inverse(task.parse_action("(drop ball1 room2 left)"))) == "(pick ball1 room2 left)"


def _forgetful_putback(raw: dict) -> None:
    # drops the ball back but forgets that the gripper is free again
    raw["virtual_actions"] = {"putback": {
        "parameters": ["?b - ball", "?room - room", "?g - gripper"],
        "precondition": ["(carry ?b ?g)", "(robot-at robot1 ?room)"],
        "add": ["(at ?b ?room)"], "delete": ["(carry ?b ?g)"]}}
    raw["inverse"]["pick"] = {"action": "putback", "args": [0, 1, 2]}


@pytest.mark.parametrize("edit, key, why", [
    (_forgetful_putback, "inverse.pick", "state not restored"),
    (lambda raw: raw["inverse"]["move"].__setitem__("args", [0, 1]), "inverse.move", "not applicable"),
])
def test_an_inverse_that_does_not_undo_is_one_line_naming_file_and_key(edit, key, why, tmp_path):
    folder = copy_domain(tmp_path, "badinverse", edit)
    domain = load_domain(folder)  # well-formed: only sampling states shows the map is wrong
    with pytest.raises(InputError) as ei:
        require_inverse_map(domain, generate(domain, 3, 1, seed=0)[0].task(domain))
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith(f"{folder / 'domain.yaml'}: {key}: does not undo") and why in msg
    p = cli("ip-generate", f"domain={folder}", "count=2", f"out={tmp_path / 'o'}")
    err = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(err) == 1 and key in err[0] and str(folder) in err[0], p.stderr
    assert not (tmp_path / "o").exists(), "nothing written for a broken domain"
    cfg = composed([f"domain.path={folder}", "count=1", f"run_dir={tmp_path / 'run'}", "method=inverse_prompt"])
    with pytest.raises(InputError, match=key.replace(".", r"\.")):
        run(cfg, lm_factory=oracle_factory(folder))
