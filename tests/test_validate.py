"""The external validator and ``ip-validate``: verdicts against unified-planning, messages, bad input."""

from __future__ import annotations

import json
import random
import subprocess
from pathlib import Path

import pytest
from sim_helpers import DOMAINS, make_task, up_problem, up_verdict

from ip_runtime.cli.validate import main
from ip_runtime.domains import DOMAINS_DIR, load_domain
from ip_runtime.validation.external import goal_feedback, step_feedback, validate_plan
from ip_runtime.planning.generators import generate
from ip_runtime.sim.plans import parse_plan

REPO = Path(__file__).resolve().parent.parent
SCRIPT = REPO / ".venv" / "bin" / "ip-validate"


def run(capsys, *argv: str) -> tuple[int, str, str]:
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return rc, out, err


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


@pytest.mark.parametrize("name", DOMAINS)
def test_ip_validate_agrees_with_unified_planning(name, tmp_path, capsys):
    domain = load_domain(name)
    rng = random.Random(name)
    counts = {"valid": 0, "step": 0, "goal": 0}
    for p in generate(domain, 3, 3, seed=21):
        prob_file = tmp_path / f"{p.problem_id}.pddl"
        prob_file.write_text(p.pddl)
        task = p.task(domain)
        up = up_problem(domain, p.pddl)
        for k, plan in enumerate(_plans(task, list(p.plan), rng)):
            plan_file = tmp_path / f"{p.problem_id}-{k}.plan"
            plan_file.write_text("".join(f"{a}\n" for a in plan))
            rc, out, err = run(capsys, domain.pddl_path, prob_file, plan_file, "--json")
            assert err == ""
            got = json.loads(out)
            expected = up_verdict(up, plan)
            assert (got["valid"], got["first_failure"]) == expected, (p.problem_id, plan)
            assert rc == (0 if got["valid"] else 1)
            assert len(got["steps"]) == (len(plan) if got["first_failure"] is None else got["first_failure"] + 1)
            assert bool(got["feedback"]) != got["valid"]
            counts["valid" if got["valid"] else ("goal" if got["first_failure"] is None else "step")] += 1
    # the mix covers every verdict
    assert min(counts.values()) >= 3, counts


@pytest.mark.parametrize("name", DOMAINS)
def test_step_effects_match_unified_planning_states(name):
    from unified_planning.io import PDDLReader
    from unified_planning.shortcuts import SequentialSimulator

    from ip_runtime.sim.compiled import CompiledTask

    domain = load_domain(name)
    p = generate(domain, 3, 1, seed=2)[0]
    task = p.task(domain)
    up = up_problem(domain, p.pddl)
    atoms = CompiledTask(task).atoms

    def true_atoms(state) -> set[str]:
        out = set()
        for a in atoms:
            pred, *args = a[1:-1].split()
            if state.get_value(up.fluent(pred)(*[up.object(x) for x in args])).bool_constant_value():
                out.add(a)
        return out

    result = validate_plan(domain, task, parse_plan(task, "\n".join(p.plan)))
    plan = PDDLReader().parse_plan_string(up, "\n".join(p.plan))
    with SequentialSimulator(up, name="sequential_simulator") as sim:
        s = sim.get_initial_state()
        for step, ai in zip(result.steps, plan.actions):
            before = true_atoms(s)
            s = sim.apply(s, ai)
            after = true_atoms(s)
            assert step.added == sorted(after - before) and step.deleted == sorted(before - after)
    assert result.final_state == sorted(true_atoms(s))


# ---------------------------------------------------------------------------------------------- JSON
def test_json_fields(tmp_path, capsys):
    prob = tmp_path / "p.pddl"
    domain = load_domain("blocksworld")
    prob.write_text(domain.problem_pddl(
        "p", 3, ["(arm-empty)", "(on-table b1)", "(on b2 b1)", "(clear b2)", "(on-table b3)", "(clear b3)"],
        ["(on b1 b2)", "(on b2 b3)", "(on-table b3)"]))
    plan = tmp_path / "x.plan"
    plan.write_text("; a comment line\n(unstack b2 b1)  ; take b2 off\n\n(pickup b1)\n(stack b2 b3)\n")
    rc, out, err = run(capsys, "blocksworld", prob, plan, "--json")
    assert rc == 1 and err == ""
    got = json.loads(out)
    assert {"valid", "first_failure", "steps", "unsatisfied_goals", "feedback", "final_state"} <= set(got)
    assert got["valid"] is False and got["first_failure"] == 1
    s0, s1 = got["steps"]
    assert s0 == {"index": 0, "action": "(unstack b2 b1)", "applicable": True, "unsatisfied": [],
                  "added": ["(clear b1)", "(holding b2)"], "deleted": ["(arm-empty)", "(clear b2)", "(on b2 b1)"]}
    assert s1["action"] == "(pickup b1)" and s1["applicable"] is False
    assert s1["unsatisfied"] == ["(arm-empty)"] and s1["added"] == s1["deleted"] == []
    assert got["feedback"] == ("Step 2 (pickup b1) is wrong: the arm is already holding b2. "
                               "Put b2 down first with (putdown b2), or stack it.")
    assert got["unsatisfied_goals"] == ["(on b1 b2)", "(on b2 b3)"]
    assert "(holding b2)" in got["final_state"]
    # the human summary
    rc, out, _ = run(capsys, "blocksworld", prob, plan)
    assert rc == 1 and out.startswith("invalid: step 2 of 3 (pickup b1) is not applicable") and "feedback: Step 2" in out


def test_valid_and_goal_failure_summaries(tmp_path, capsys):
    d = load_domain("ballmoving")
    p = generate(d, 3, 1, seed=0)[0]
    prob = tmp_path / "p.pddl"
    prob.write_text(p.pddl)
    good = tmp_path / "good.plan"
    good.write_text("\n".join(p.plan))
    assert run(capsys, DOMAINS_DIR / "ballmoving", prob, good)[:2] == (0, f"valid: all {len(p.plan)} steps apply and the goal holds\n")
    empty = tmp_path / "empty.plan"
    empty.write_text("; nothing\n")
    rc, out, _ = run(capsys, DOMAINS_DIR / "ballmoving" / "domain.yaml", prob, empty, "--json")
    got = json.loads(out)
    assert rc == 1 and got["first_failure"] is None and got["steps"] == []
    assert got["feedback"].startswith("The goal is not reached: ")


# ------------------------------------------------------------------------------------------ messages
def _msg(domain_name: str, n: int, init: list[str], plan: list[str], goal=("(arm-empty)",), neg=()) -> str:
    d = load_domain(domain_name)
    task = make_task(d, n, init, list(goal), list(neg))
    return validate_plan(d, task, parse_plan(task, "\n".join(plan))).feedback


BW = ["(arm-empty)", "(on-table b1)", "(on b2 b1)", "(clear b2)", "(on-table b3)", "(clear b3)"]


@pytest.mark.parametrize("plan, expected", [
    (["(pickup b3)", "(pickup b2)"], "Step 2 (pickup b2) is wrong: the arm is already holding b3. Put b3 down first"),
    (["(pickup b3)", "(unstack b2 b1)"], "the arm is already holding b3"),
    (["(pickup b1)"], "Step 1 (pickup b1) is wrong: b1 is not clear, b2 is on top of it. Unstack b2 first."),
    (["(unstack b1 b3)"], "b1 is not clear, b2 is on top of it"),
    (["(pickup b2)"], "b2 is on b1, not on the table. Use (unstack b2 b1) instead."),
    (["(unstack b3 b1)"], "b3 is on the table, not on b1. Use (pickup b3) instead."),
    (["(unstack b2 b3)"], "b2 is on b1, not on b3. Use (unstack b2 b1) instead."),
    (["(putdown b3)"], "the arm is empty, it is not holding b3"),
    (["(pickup b3)", "(putdown b1)"], "the arm is holding b3, not b1"),
    (["(stack b3 b2)"], "the arm is empty, it is not holding b3"),
    (["(pickup b3)", "(stack b1 b2)"], "the arm is holding b3, not b1"),
    (["(unstack b2 b1)", "(stack b2 b1)", "(pickup b3)", "(stack b3 b1)"],
     "Step 4 (stack b3 b1) is wrong: b1 is not clear, b2 is on top of it. Move b2 away first."),
])
def test_blocksworld_messages(plan, expected):
    assert expected in _msg("blocksworld", 3, BW, plan, goal=("(on b1 b2)", "(on b2 b3)", "(on-table b3)"))


BM = ["(arm-empty)", "(robot-at robot1 room1)", "(at ball1 room1)", "(at ball2 room2)"]


@pytest.mark.parametrize("plan, expected", [
    (["(pick ball1 room1)", "(move robot1 room1 room2)", "(pick ball2 room2)"],
     "Step 3 (pick ball2 room2) is wrong: the robot is already carrying ball1. Drop ball1 first."),
    (["(pick ball2 room2)"], "the robot is in room1, not in room2. Move it first with (move robot1 room1 room2)."),
    (["(pick ball2 room1)"], "ball2 is in room2, not in room1"),
    (["(drop ball1 room1)"], "the robot is not carrying anything. Pick ball1 up"),
    (["(pick ball1 room1)", "(drop ball2 room1)"], "the robot is carrying ball1, not ball2. Drop ball1 instead."),
    (["(pick ball1 room1)", "(drop ball1 room3)"], "the robot is in room1, not in room3. Move it first with (move robot1 room1 room3)."),
    (["(move robot1 room2 room3)"], "robot1 is in room1, not in room2. Move from room1 instead."),
])
def test_ballmoving_messages(plan, expected):
    assert expected in _msg("ballmoving", 2, BM, plan, goal=("(at ball1 room2)", "(at ball2 room2)"))


@pytest.mark.parametrize("plan, expected", [
    (["(pick ingredient1)", "(pick ingredient2)"], "the arm is already holding ingredient1. Put ingredient1 down first"),
    (["(pick ingredient1)", "(putdown ingredient1)", "(pick ingredient1)"],
     "Step 3 (pick ingredient1) is wrong: ingredient1 has already been picked once and cannot be picked again."),
    (["(pick ingredient1)", "(pick ingredient1)"], "ingredient1 has already been picked once"),
    (["(putdown ingredient1)"], "the arm is empty, it is not holding ingredient1"),
    (["(pick ingredient2)", "(putdown ingredient1)"], "the arm is holding ingredient2, not ingredient1"),
    (["(add ingredient1 pot1)"], "the arm is empty, it is not holding ingredient1. Pick ingredient1 up"),
    (["(pick ingredient2)", "(add ingredient1 pot1)"], "the arm is holding ingredient2, not ingredient1"),
])
def test_cooking_messages(plan, expected):
    assert expected in _msg("cooking", 2, ["(arm-empty)"], plan, goal=("(contain pot1 ingredient1)",))


def test_goal_messages_first_unsatisfied_in_goal_order():
    goal = ("(on b1 b2)", "(on b2 b3)", "(on-table b3)")
    assert _msg("blocksworld", 3, BW, ["(unstack b2 b1)", "(stack b2 b3)"], goal) == (
        "The goal is not reached: b1 should be on top of b2.")
    assert _msg("blocksworld", 3, BW, [], ("(on-table b2)", "(on b1 b2)")) == (
        "The goal is not reached: b2 should be on the table at the bottom of the tower.")
    assert _msg("ballmoving", 2, BM, [], ("(at ball2 room2)", "(at ball1 room4)")) == (
        "The goal is not reached: ball1 should be in room4.")
    neg = [f"(contain pot1 ingredient{i})" for i in range(2, 7)]
    plan = ["(pick ingredient1)", "(add ingredient1 pot1)", "(putdown ingredient1)", "(pick ingredient3)",
            "(add ingredient3 pot1)"]
    assert _msg("cooking", 1, ["(arm-empty)"], plan, ("(contain pot1 ingredient1)",), neg) == (
        "The goal is not reached: pot1 contains ingredient3, which its recipe does not list.")
    assert _msg("cooking", 1, ["(arm-empty)"], [], ("(contain pot1 ingredient1)",), neg) == (
        "The goal is not reached: pot1 should contain ingredient1 but does not.")


def test_no_success_before_the_last_step():
    d = load_domain("blocksworld")
    task = make_task(d, 3, BW, ["(holding b3)"])
    # the goal holds after step 1, but the plan goes on: judged after the last step only
    r = validate_plan(d, task, parse_plan(task, "(pickup b3)\n(putdown b3)"))
    assert not r.valid and r.first_failure is None and r.unsatisfied_goals == ["(holding b3)"]
    r = validate_plan(d, task, parse_plan(task, "(pickup b3)\n(pickup b1)"))
    assert not r.valid and r.first_failure == 1


def test_generic_messages_without_rules():
    d = load_domain("cooking")
    task = make_task(d, 1, ["(arm-empty)"], ["(contain pot1 ingredient1)"], ["(contain pot1 ingredient2)"])
    s = parse_plan(task, "(pick ingredient1)")[0].apply(task.init)
    ga = task.parse_action("(pick ingredient1)")
    assert step_feedback(None, task, s, ga, 1) == (
        "Step 2 (pick ingredient1) is wrong: its precondition is not met: (arm-empty) does not hold; "
        "(picked ingredient1) holds but must not. Before this step, make (arm-empty) true and make "
        "(picked ingredient1) false, or choose another action.")
    assert step_feedback(d, task, task.init, ga, 0) == ""
    assert goal_feedback(None, task, task.init) == (
        "The goal is not reached: (contain pot1 ingredient1) should hold at the end of the plan but does not.")
    s2 = frozenset({"(contain pot1 ingredient1)", "(contain pot1 ingredient2)"})
    assert goal_feedback(None, task, s2) == (
        "The goal is not reached: (contain pot1 ingredient2) holds at the end of the plan but must not.")
    assert goal_feedback(d, task, frozenset({"(contain pot1 ingredient1)"})) == ""


def test_rule_whose_lookup_fails_falls_through_to_generic():
    # an inconsistent state: the arm is not empty but holds nothing, so "holding {held}" cannot be said
    d = load_domain("blocksworld")
    task = make_task(d, 2, ["(on-table b1)", "(clear b1)", "(on-table b2)", "(clear b2)"], ["(on b1 b2)"])
    r = validate_plan(d, task, parse_plan(task, "(pickup b1)"))
    assert r.steps[0].unsatisfied == ["(arm-empty)"]
    assert r.feedback.startswith("Step 1 (pickup b1) is wrong: its precondition is not met: (arm-empty) does not hold")


def test_unknown_domain_pddl_gets_generic_messages(tmp_path, capsys):
    text = (DOMAINS_DIR / "blocksworld" / "domain.pddl").read_text().replace("(domain blocksworld)", "(domain bw2)")
    (tmp_path / "d.pddl").write_text(text)
    d = load_domain("blocksworld")
    prob = d.problem_pddl("p", 2, ["(arm-empty)", "(on-table b1)", "(on b2 b1)", "(clear b2)"], ["(on b1 b2)"])
    (tmp_path / "p.pddl").write_text(prob.replace("(:domain blocksworld)", "(:domain bw2)"))
    (tmp_path / "x.plan").write_text("(pickup b1)\n")
    rc, out, err = run(capsys, tmp_path / "d.pddl", tmp_path / "p.pddl", tmp_path / "x.plan", "--json")
    assert rc == 1 and json.loads(out)["feedback"].startswith("Step 1 (pickup b1) is wrong: its precondition is not met")
    # the known domain's PDDL, copied elsewhere, still gets the hand-written messages
    (tmp_path / "k.pddl").write_text((DOMAINS_DIR / "blocksworld" / "domain.pddl").read_text())
    (tmp_path / "q.pddl").write_text(prob)
    rc, out, err = run(capsys, tmp_path / "k.pddl", tmp_path / "q.pddl", tmp_path / "x.plan", "--json")
    assert rc == 1 and "b2 is on top of it" in json.loads(out)["feedback"]


# ------------------------------------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    t = tmp_path_factory.mktemp("bad")
    d = load_domain("blocksworld")
    prob = d.problem_pddl("p", 2, ["(arm-empty)", "(on-table b1)", "(clear b1)", "(on-table b2)", "(clear b2)"],
                          ["(on b1 b2)"])
    f = {"dir": t}
    f["domain"] = d.pddl_path
    f["problem"] = t / "p.pddl"
    f["problem"].write_text(prob)
    f["plan"] = t / "ok.plan"
    f["plan"].write_text("(pickup b1)\n(stack b1 b2)\n")
    f["bad_problem"] = t / "bad.pddl"
    f["bad_problem"].write_text(prob.replace("  (:init", "  (:init\n    (on-table b1", 1))
    f["bad_domain"] = t / "baddomain.pddl"
    f["bad_domain"].write_text(d.pddl_path.read_text().replace(":precondition (holding ?ob)", ":precondition (holding ?ob", 1))
    f["cooking_problem"] = t / "c.pddl"
    f["cooking_problem"].write_text(generate(load_domain("cooking"), 2, 1, seed=0)[0].pddl)
    f["bad_object_problem"] = t / "o.pddl"
    f["bad_object_problem"].write_text(prob.replace("(on-table b2)", "(on-table b7)"))
    for key, text in {"unknown_action": "(pickup b1)\n(fly b1 b2)\n", "unknown_object": "(pickup b9)\n",
                      "arity": "(pickup b1 b2)\n", "unparseable": "(pickup b1)\npickup b2\n",
                      "nested": "(stack (b1) b2)\n", "two_on_a_line": "(pickup b1) (stack b1 b2)\n",
                      "binary": None}.items():
        f[key] = t / f"{key}.plan"
        if text is None:
            f[key].write_bytes(b"\xff\xfe(pickup b1)\x00\n")
        else:
            f[key].write_text(text)
    return f


def _bad_cases(f):
    return {
        "missing domain": ([f["dir"] / "nope.pddl", f["problem"], f["plan"]], "domain file not found"),
        "unknown domain name": (["towers", f["problem"], f["plan"]], "unknown domain 'towers'"),
        "missing problem": ([f["domain"], f["dir"] / "nope.pddl", f["plan"]], "problem file not found"),
        "missing plan": ([f["domain"], f["problem"], f["dir"] / "nope.plan"], "plan file not found"),
        "problem is a directory": ([f["domain"], f["dir"], f["plan"]], "is a directory"),
        "plan is a directory": ([f["domain"], f["problem"], f["dir"]], "is a directory"),
        "domain dir without files": ([f["dir"], f["problem"], f["plan"]], "directory without domain.yaml"),
        # the line of the missing ')' itself (the parser noticed it one line later)
        "problem syntax error": ([f["domain"], f["bad_problem"], f["plan"]], "bad.pddl:7: PDDL syntax error: missing ')'"),
        "domain syntax error": ([f["bad_domain"], f["problem"], f["plan"]], "baddomain.pddl:20: PDDL syntax error: missing ')'"),
        "unknown action": ([f["domain"], f["problem"], f["unknown_action"]], "unknown_action.plan:2: action: unknown action 'fly'"),
        "unknown object": ([f["domain"], f["problem"], f["unknown_object"]], "unknown_object.plan:1: action: unknown object 'b9'"),
        "unknown object in problem": ([f["domain"], f["bad_object_problem"], f["plan"]], "unknown object 'b7'"),
        "wrong arity": ([f["domain"], f["problem"], f["arity"]], "arity.plan:1: action: pickup takes 1 arguments"),
        "unparseable line": ([f["domain"], f["problem"], f["unparseable"]], "unparseable.plan:2: not an atom"),
        "nested parentheses": ([f["domain"], f["problem"], f["nested"]], "nested.plan:1: not an atom"),
        "two actions on a line": ([f["domain"], f["problem"], f["two_on_a_line"]], "two_on_a_line.plan:1: not an atom"),
        "binary plan": ([f["domain"], f["problem"], f["binary"]], "cannot read plan file"),
        "problem for another domain": ([f["domain"], f["cooking_problem"], f["plan"]], "problem is for domain 'cooking'"),
        "missing arguments": ([f["domain"], f["problem"]], "the following arguments are required: PLAN"),
        "unknown option": ([f["domain"], f["problem"], f["plan"], "--jsn"], "unrecognized arguments: --jsn"),
    }


CASES = list(_bad_cases({k: Path(k) for k in ("dir", "domain", "problem", "plan", "bad_problem", "bad_domain",
                                               "cooking_problem", "bad_object_problem", "unknown_action",
                                               "unknown_object", "arity", "unparseable", "nested",
                                               "two_on_a_line", "binary")}))


@pytest.mark.parametrize("case", CASES)
def test_bad_input_exits_2_with_one_line(case, files, capsys):
    argv, expected = _bad_cases(files)[case]
    rc, out, err = run(capsys, *argv)
    assert rc == 2, (case, out, err)
    assert out == ""
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith("ip-validate: error: ") and "Traceback" not in err
    assert expected in err, err


def test_a_good_parse_after_a_syntax_error(files, capsys):
    assert run(capsys, files["domain"], files["bad_problem"], files["plan"])[0] == 2
    assert run(capsys, files["bad_domain"], files["problem"], files["plan"])[0] == 2
    assert run(capsys, files["domain"], files["problem"], files["plan"])[0] == 0


def test_help_exits_0(capsys):
    rc, out, _ = run(capsys, "--help")
    assert rc == 0 and "DOMAIN PROBLEM PLAN" in out


# -------------------------------------------------------------------------------------------- script
@pytest.mark.skipif(not SCRIPT.exists(), reason="console script not installed (pip install -e . --no-deps)")
def test_console_script(files):
    ok = subprocess.run([SCRIPT, "blocksworld", files["problem"], files["plan"]], capture_output=True, text=True,
                        timeout=600)
    assert ok.returncode == 0 and ok.stdout.startswith("valid") and ok.stderr == ""
    bad = subprocess.run([SCRIPT, files["domain"], files["bad_problem"], files["plan"], "--json"],
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and bad.stdout == "" and bad.stderr.count("\n") == 1 and "Traceback" not in bad.stderr
    assert "bad.pddl:7:" in bad.stderr
    inv = subprocess.run([SCRIPT, files["domain"], files["problem"], files["unknown_object"].with_name("arity.plan")],
                         capture_output=True, text=True, timeout=600)
    assert inv.returncode == 2
    (files["dir"] / "short.plan").write_text("(pickup b1)\n")
    short = subprocess.run([SCRIPT, files["domain"], files["problem"], files["dir"] / "short.plan", "--json"],
                           capture_output=True, text=True, timeout=600)
    assert short.returncode == 1 and json.loads(short.stdout)["unsatisfied_goals"] == ["(on b1 b2)"]
