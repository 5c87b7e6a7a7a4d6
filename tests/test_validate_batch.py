"""Validation at scale: ``ip-validate --batch``, the Python API, plans as planners write them, parse errors.

Batch mode and `ip_runtime.validation.validator.validate_plan` are compared with unified-planning on the agreement
corpus of test_validate.py (reference, random, walked and mutated plans) over the built-in domains and
the IPC domains of tests/data/ipc, first failing step included.
"""

from __future__ import annotations

import io
import json
import os
import random
import subprocess
import sys
from pathlib import Path

import pytest
from sim_helpers import DOMAINS, up_problem, up_verdict
from test_validate import _plans

from ip_runtime.cli.validate import batch, main
from ip_runtime.domains import DOMAINS_DIR, load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.generators import generate, read_problem_set
from ip_runtime.sim.model import DomainModel, ProblemModel
from ip_runtime.validation.validator import Validator, validate_plan

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "tests" / "data" / "ipc"
ENV = {**os.environ, "PYTHONPATH": str(REPO), "LITELLM_LOCAL_MODEL_COST_MAP": "True"}


def _corpus(tmp_path: Path) -> list[dict]:
    """Manifest rows with the expected (valid, first failure) by unified-planning."""
    rows = []
    sets = []
    for name in DOMAINS + ("gripper",):
        d = load_domain(name)
        sets.append((d, generate(d, 3, 2, seed=21)))
    for name in ("logistics", "tyreworld"):
        d = load_domain(DATA / name)
        sets.append((d, read_problem_set(d, DATA / name)))
    for d, problems in sets:
        rng = random.Random(d.name)
        for p in problems:
            prob = tmp_path / f"{d.name}-{p.problem_id}.pddl"
            prob.write_text(p.pddl)
            up = up_problem(d, p.pddl)
            task = p.task(d)
            for k, plan in enumerate(_plans(task, list(p.plan), rng)):
                f = tmp_path / f"{d.name}-{p.problem_id}-{k}.plan"
                f.write_text("".join(f"{a}\n" for a in plan))
                row = {"domain": str(d.pddl_path), "problem": str(prob), "id": f.name}
                if k % 3 == 0:
                    row["plan_text"] = f.read_text()
                else:
                    row["plan"] = str(f)
                rows.append((row, up_verdict(up, plan)))
    return rows


def test_batch_and_api_agree_with_unified_planning(tmp_path):
    corpus = _corpus(tmp_path)
    manifest = tmp_path / "m.jsonl"
    manifest.write_text("".join(json.dumps(r) + "\n" for r, _ in corpus))
    out, err = io.StringIO(), io.StringIO()
    rc = batch(str(manifest), out=out, err=err)
    got = [json.loads(line) for line in out.getvalue().splitlines()]
    assert len(got) == len(corpus)
    kinds = {"valid": 0, "step": 0, "goal": 0}
    for (row, expected), g in zip(corpus, got):
        assert g["id"] == row["id"] and g["error"] is None
        assert (g["valid"], g["first_failure"]) == expected, row
        plan = row.get("plan") or row["plan_text"]
        r = validate_plan(row["domain"], row["problem"], Path(plan) if "plan" in row else plan)
        assert (r.valid, r.first_failure) == expected and r.to_json() == {k: g[k] for k in r.to_json()}
        kinds["valid" if r.valid else ("goal" if r.first_failure is None else "step")] += 1
    assert min(kinds.values()) >= 20, kinds
    assert rc == 1 and f"{len(corpus)} plans: {kinds['valid']} valid, {len(corpus) - kinds['valid']} invalid, 0 bad" \
        in err.getvalue()


def _files(tmp_path):
    d = load_domain("blocksworld")
    prob = tmp_path / "p.pddl"
    prob.write_text(d.problem_pddl("p", 2, ["(arm-empty)", "(on-table b1)", "(clear b1)", "(on-table b2)",
                                            "(clear b2)"], ["(on b1 b2)"]))
    good = tmp_path / "good.plan"
    good.write_text("(pickup b1)\n(stack b1 b2)\n")
    return d, prob, good


def test_batch_exit_codes_ids_and_bad_lines(tmp_path):
    d, prob, good = _files(tmp_path)
    ok = {"domain": "blocksworld", "problem": "p.pddl", "plan": "good.plan", "id": 7}
    m = tmp_path / "ok.jsonl"
    m.write_text(json.dumps(ok) + "\n\n" + json.dumps({**ok, "id": "two"}) + "\n")
    out, err = io.StringIO(), io.StringIO()
    assert batch(str(m), out=out, err=err) == 0  # relative paths are read from the manifest's folder
    rows = [json.loads(x) for x in out.getvalue().splitlines()]
    assert [r["id"] for r in rows] == [7, "two"] and all(r["valid"] and r["error"] is None for r in rows)
    assert set(rows[0]) == {"valid", "first_failure", "steps", "unsatisfied_goals", "feedback", "final_state",
                            "plan_length", "total_cost", "cost_kind", "id", "error"}
    assert (rows[0]["total_cost"], rows[0]["cost_kind"]) == (rows[0]["plan_length"], "unit")  # no :action-costs
    assert "2 plans: 2 valid, 0 invalid, 0 bad input" in err.getvalue()
    lines = [
        json.dumps({**ok, "plan_text": "(pickup b2)\n", "plan": None}),  # both
        json.dumps({"domain": "blocksworld", "problem": "p.pddl", "plan_text": "(pickup b2)\n", "id": "short"}),
        "{not json",
        json.dumps(["a", "list"]),
        json.dumps({**ok, "id": "typo", "planx": 1}),
        json.dumps({**ok, "id": "missing", "plan": "nope.plan"}),
        json.dumps({**ok, "id": "arity", "plan_text": "(pickup b1 b2)", "plan": None} | {"plan": None}),
        json.dumps({"domain": "blocksworld", "problem": "p.pddl", "plan_text": "(fly b1)", "id": "fly"}),
        json.dumps(ok),
    ]
    m.write_text("\n".join(lines) + "\n")
    out, err = io.StringIO(), io.StringIO()
    assert batch(str(m), out=out, err=err) == 2
    rows = [json.loads(x) for x in out.getvalue().splitlines()]
    assert len(rows) == len(lines)
    assert rows[0]["error"].endswith("give exactly one of plan, plan_text") and rows[0]["valid"] is None
    assert rows[1]["valid"] is False and rows[1]["error"] is None and rows[1]["unsatisfied_goals"] == ["(on b1 b2)"]
    assert "ok.jsonl:3: not a JSON line" in rows[2]["error"] and rows[2]["id"] is None
    assert "ok.jsonl:4: expected a JSON object" in rows[3]["error"]
    assert "unknown key 'planx'" in rows[4]["error"] and rows[4]["id"] == "typo"
    assert "nope.plan: plan file not found" in rows[5]["error"]
    assert "<plan_text>:1: action: unknown action 'fly'" in rows[7]["error"]
    assert rows[8]["valid"] is True
    assert all("\n" not in (r["error"] or "") for r in rows)
    assert "9 plans: 1 valid, 1 invalid, 7 bad input" in err.getvalue()


def test_batch_from_stdin_as_a_process(tmp_path):
    d, prob, good = _files(tmp_path)
    lines = [{"domain": str(d.pddl_path), "problem": str(prob), "plan": str(good), "id": i} for i in range(3)]
    lines[1]["plan_text"] = "(pickup b1)\n"
    del lines[1]["plan"]
    out = subprocess.run([str(Path(sys.executable).parent / "ip-validate"), "--batch", "-"], capture_output=True,
                         text=True, timeout=600, env=ENV, input="".join(json.dumps(x) + "\n" for x in lines))
    assert out.returncode == 1, out.stderr
    rows = [json.loads(x) for x in out.stdout.splitlines()]
    assert [r["valid"] for r in rows] == [True, False, True]
    assert out.stderr.count("\n") == 1 and "3 plans: 2 valid, 1 invalid, 0 bad input" in out.stderr


def test_batch_usage_errors(tmp_path, capsys):
    assert main(["--batch", str(tmp_path)]) == 2
    assert "manifest path is a directory" in capsys.readouterr().err
    assert main(["--batch", str(tmp_path / "none.jsonl")]) == 2
    assert "cannot read manifest" in capsys.readouterr().err
    assert main(["--batch", "-", "x"]) == 2
    assert "--batch takes no other arguments" in capsys.readouterr().err


def test_a_domain_is_parsed_once_and_a_problem_once(tmp_path, monkeypatch):
    d, prob, good = _files(tmp_path)
    calls = {"domain": 0, "problem": 0}
    real_d, real_p = DomainModel.load.__func__, ProblemModel.load.__func__

    def count_d(cls, path):
        calls["domain"] += 1
        return real_d(cls, path)

    def count_p(cls, path):
        calls["problem"] += 1
        return real_p(cls, path)

    monkeypatch.setattr(DomainModel, "load", classmethod(count_d))
    monkeypatch.setattr(ProblemModel, "load", classmethod(count_p))
    prob2 = tmp_path / "p2.pddl"
    prob2.write_text(prob.read_text())
    v = Validator()
    for _ in range(5):
        for p in (prob, prob2):
            assert v.validate(d.pddl_path, p, good).valid
    assert calls == {"domain": 1, "problem": 2}
    prob2.write_text(prob.read_text().replace("(on b1 b2)", "(on b2 b1)"))  # an edited file is read again
    os.utime(prob2, ns=(1, 1))
    assert not v.validate(d.pddl_path, prob2, good).valid and calls["problem"] == 3


def test_the_api_does_not_load_the_model_stack(tmp_path):
    d, prob, good = _files(tmp_path)
    code = (
        "import sys\n"
        "from ip_runtime.validation.validator import validate_plan\n"
        "from ip_runtime.cli.validate import main\n"
        f"r = validate_plan({str(d.pddl_path)!r}, {str(prob)!r}, {str(good)!r})\n"
        f"bad = validate_plan('blocksworld', {str(prob)!r}, '(pickup b2)')\n"
        f"rc = main([{str(d.pddl_path)!r}, {str(prob)!r}, {str(good)!r}])\n"
        "loaded = sorted(m for m in ('dspy', 'litellm', 'llama_cpp', 'pipelines', 'signatures') if m in sys.modules)\n"
        "print(r.valid, r.first_failure, type(r).__name__, bad.valid, rc, loaded)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=ENV)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[-1] == "True None ValidationResult False 0 []"


def test_the_api_takes_text_lists_and_paths(tmp_path):
    d, prob, good = _files(tmp_path)
    assert validate_plan("blocksworld", prob, ["(pickup b1)", "(stack b1 b2)"]).valid
    assert validate_plan(DOMAINS_DIR / "blocksworld", str(prob), "(pickup b1)\n(stack b1 b2)").valid
    r = validate_plan(str(d.pddl_path), prob, "(pickup b1)\n(pickup b2)\n")
    assert (r.valid, r.first_failure, r.steps[1].unsatisfied) == (False, 1, ["(arm-empty)"])
    assert "the arm is already holding b1" in r.feedback  # the built-in domain's own messages
    empty = validate_plan("blocksworld", prob, "")
    assert (empty.valid, empty.first_failure, empty.plan_length) == (False, None, 0)
    with pytest.raises(InputError, match="plan file not found"):
        validate_plan("blocksworld", prob, str(tmp_path / "missing.plan"))


# -------------------------------------------------------------------------- plans as planners write them
def test_plans_as_planners_write_them(tmp_path, capsys):
    d, prob, good = _files(tmp_path)
    timed = tmp_path / "timed.plan"
    timed.write_text("0: (PICKUP B1) [1]\n1.000:   (Stack b1 B2)  [1.000]\n; cost = 2 (unit cost)\n")
    assert main(["blocksworld", str(prob), str(timed)]) == 0
    assert capsys.readouterr().out == "valid: all 2 steps apply and the goal holds\n"
    upper = tmp_path / "P.PDDL"
    upper.write_text(prob.read_text().upper())
    dom = tmp_path / "D.PDDL"
    dom.write_text((DOMAINS_DIR / "blocksworld" / "domain.pddl").read_text().upper())
    assert main([str(dom), str(upper), str(timed), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["final_state"][0] == "(arm-empty)"
    bad = tmp_path / "bad.plan"
    bad.write_text("0: (pickup b1) [1] extra\n")
    assert main(["blocksworld", str(prob), str(bad)]) == 2
    assert "bad.plan:1: not an atom" in capsys.readouterr().err


def test_a_domain_named_in_mixed_case(tmp_path, capsys):
    dom = tmp_path / "domain.pddl"
    dom.write_text((DATA / "logistics" / "domain.pddl").read_text().replace("(domain logistics)",
                                                                          "(domain Logistics-Typed)"))
    prob = tmp_path / "p.pddl"
    prob.write_text((DATA / "logistics" / "prob01.pddl").read_text().replace("(:domain logistics)",
                                                                             "(:domain LOGISTICS-typed)"))
    plan = tmp_path / "p.plan"
    plan.write_text("(load-truck obj11 tru1 pos1)\n(DRIVE-TRUCK tru1 pos1 apt1 cit1)\n(unload-truck obj11 tru1 apt1)\n")
    assert main([str(dom), str(prob), str(plan)]) == 0


# -------------------------------------------------------------------------------------- parse errors
BW = (DOMAINS_DIR / "blocksworld" / "domain.pddl").read_text()


def _err(capsys, tmp_path, domain_text: str, problem_text: str | None = None) -> str:
    dom = tmp_path / "d.pddl"
    dom.write_text(domain_text)
    prob = tmp_path / "p.pddl"
    prob.write_text(problem_text or load_domain("blocksworld").problem_pddl("p", 1, ["(arm-empty)"], ["(arm-empty)"]))
    plan = tmp_path / "x.plan"
    plan.write_text("")
    assert main([str(dom), str(prob), str(plan)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    return err


@pytest.mark.parametrize("line", [9, 14, 20, 26])
def test_a_missing_paren_is_reported_at_its_line(tmp_path, capsys, line):
    lines = BW.split("\n")
    assert lines[line - 1].rstrip().endswith(")")
    lines[line - 1] = lines[line - 1].rstrip()[:-1]
    err = _err(capsys, tmp_path, "\n".join(lines))
    assert f"d.pddl:{line}: PDDL syntax error: missing ')'" in err, err


def test_a_missing_paren_in_a_problem_and_an_extra_one(tmp_path, capsys):
    prob = load_domain("blocksworld").problem_pddl("p", 2, ["(arm-empty)", "(on-table b1)", "(clear b1)"], ["(on b1 b2)"])
    lines = prob.split("\n")
    k = next(i for i, x in enumerate(lines) if "(on-table b1)" in x)
    lines[k] = lines[k].replace("(on-table b1)", "(on-table b1")
    assert f"p.pddl:{k + 1}: PDDL syntax error: missing ')'" in _err(capsys, tmp_path, BW, "\n".join(lines))
    lines[k] = lines[k].replace("(on-table b1", "(on-table b1))")
    assert f"p.pddl:{k + 1}: PDDL syntax error: unbalanced ')'" in _err(capsys, tmp_path, BW, "\n".join(lines))


def test_an_unknown_requirement_is_named(tmp_path, capsys):
    err = _err(capsys, tmp_path, BW.replace("(:requirements :strips :typing)", "(:requirements :strips :durative-actions)"))
    assert "d.pddl:4: durative actions (:durative-actions) are not supported: only classical planning" in err
    err = _err(capsys, tmp_path, BW.replace(":typing)", ":typing :timed-initial-literals)"))
    assert "timed initial literals (:timed-initial-literals) are not supported" in err
    err = _err(capsys, tmp_path, BW.replace(":typing)", ":typing :hierarchy)"))
    assert "unsupported requirement :hierarchy (supported: :strips, :typing" in err
    # :numeric-fluents declared is read as Fast Downward reads it; a numeric construct in use is refused by name
    text = BW.replace(":typing)", ":typing :numeric-fluents)").replace("(:action", "(:functions (fuel) - number)\n  (:action", 1)
    err = _err(capsys, tmp_path, text.replace(":precondition (holding ?ob)", ":precondition (and (holding ?ob) (> (fuel) 0))"))
    assert "action putdown precondition: numeric fluents are not supported (only action costs" in err, err


def test_negative_preconditions_without_the_requirement_are_accepted_like_unified_planning(tmp_path):
    text = BW.replace(":precondition (holding ?ob)", ":precondition (and (holding ?ob) (not (arm-empty)))")
    dom = tmp_path / "d.pddl"
    dom.write_text(text)
    model = DomainModel.load(dom)
    assert model.schemas["putdown"].pre_neg == (("arm-empty", ()),)
    from unified_planning.io import PDDLReader

    prob = load_domain("blocksworld").problem_pddl("p", 1, ["(holding b1)"], ["(on-table b1)"])
    up = PDDLReader().parse_problem_string(text, prob)
    assert up_verdict(up, ["(putdown b1)"]) == (True, None)
    pf = tmp_path / "p.pddl"
    pf.write_text(prob)
    assert validate_plan(dom, pf, "(putdown b1)").valid


def test_action_costs_are_read_and_ignored(tmp_path):
    # IPC 2008+ domains (barman, floortile, termes) declare :action-costs and (increase (total-cost) n)
    dom = tmp_path / "d.pddl"
    dom.write_text("""(define (domain costly) (:requirements :strips :typing :action-costs)
 (:types a) (:predicates (p ?x - a) (q ?x - a)) (:functions (total-cost) - number)
 (:action go :parameters (?x - a) :precondition (p ?x) :effect (and (q ?x) (not (p ?x)) (increase (total-cost) 2))))""")
    prob = tmp_path / "p.pddl"
    prob.write_text("(define (problem x) (:domain costly) (:objects o u - a) (:init (p o) (= (total-cost) 0))"
                    " (:goal (and (q o))) (:metric minimize (total-cost)))")
    from unified_planning.io import PDDLReader

    up = PDDLReader().parse_problem(str(dom), str(prob))
    for plan in (["(go o)"], ["(go u)"], ["(go o)", "(go o)"], []):
        r = validate_plan(dom, prob, plan)
        assert (r.valid, r.first_failure) == up_verdict(up, plan), plan
