"""ip-verify: given plans judged by a method's validator chain, beside the simulator's truth.

Scripted models whose mistakes are known give confusion counts that are computed here independently (a
plain simulation loop over the plan, not ip-verify's code path); the rule-based external validator with
the true task is sound on reference, random, walked and mutated plans of every shipped domain and of two
IPC domains; resume, bad input, run directories with their recorded claims, name maps, the report and the
viewer.
"""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import pytest
from sim_helpers import DOMAINS
from test_validate import _plans

from ip_runtime.cli.run import CONF_DIR
from ip_runtime.cli.validate import batch
from ip_runtime.domains import load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.generators import generate, read_problem_set
from ip_runtime.lm import current_tags
from ip_runtime.records.episode import read_jsonl
from ip_runtime.sim.model import Task
from ip_runtime.verify import read_verifications, run
from support import configs
from support.configs import METHODS
from support.scripted import oracle_for, scripted_lm

REPO = Path(__file__).resolve().parent.parent
DATA = REPO / "tests" / "data" / "ipc"
BIN = Path(sys.executable).parent
ENV = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}


def composed(overrides: list[str], name: str = "verify"):
    """An ip-verify config (``name="config"``: an ip-run one)."""
    return configs.composed(overrides, name)


def truth(task: Task, plan: list[str]) -> tuple[bool, int | None]:
    """(valid, first invalid position; len(plan) when only the goal fails), by a plain simulation loop."""
    state = task.init
    for k, a in enumerate(plan):
        ga = task.parse_action(a)
        if not (ga.pre_pos <= state and not (ga.pre_neg & state)):
            return False, k
        state = (state - ga.delete) | ga.add
    ok = task.goal_pos <= state and not (task.goal_neg & state)
    return ok, None if ok else len(plan)


def corpus(tmp_path: Path, sets, seed: str = "verify") -> tuple[Path, dict[str, tuple[Task, list[str]]]]:
    """A manifest of reference, random, walked and mutated plans; id -> (true task, plan)."""
    rows, known = [], {}
    for d, problems in sets:
        rng = random.Random(f"{seed}/{d.name}")
        for p in problems:
            prob = tmp_path / f"{d.name}-{p.problem_id}.pddl"
            prob.write_text(p.pddl)
            task = p.task(d)
            for k, plan in enumerate(_plans(task, list(p.plan), rng)):
                ident = f"{d.name}-{p.problem_id}-{k}"
                rows.append({"id": ident, "domain": str(d.pddl_path), "problem": prob.name,
                             "plan_text": "".join(f"{a}\n" for a in plan)})
                known[ident] = (task, plan)
    manifest = tmp_path / "plans.jsonl"
    manifest.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return manifest, known


def blocksworld_corpus(tmp_path: Path, count: int = 3):
    d = load_domain("blocksworld")
    problems = generate(d, 3, count, seed=5)
    manifest, known = corpus(tmp_path, [(d, problems)])
    return d, problems, manifest, known


def records(run_dir: Path):
    recs, _, _ = read_verifications([run_dir / "verifications.jsonl"])
    return {r.id: r for r in recs}


def factory(answer):
    return lambda writer: scripted_lm(answer, writer)[0]


# ------------------------------------------------------------------------------ the sound check
def test_external_validator_is_sound_on_every_shipped_domain(tmp_path):
    sets = [(load_domain(n), generate(load_domain(n), 3, 2, seed=21)) for n in DOMAINS + ("gripper",)]
    for name in ("logistics", "tyreworld"):
        d = load_domain(DATA / name)
        sets.append((d, read_problem_set(d, DATA / name)))
    manifest, known = corpus(tmp_path, sets)
    out = tmp_path / "batch.jsonl"
    with out.open("w") as fh:
        batch(str(manifest), out=fh, err=open(os.devnull, "w"))
    by_validate = {r["id"]: r for r in read_jsonl(out)}
    for extra in ([], ["verify.all_steps=true"], ["verify.claims=true"]):
        run_dir = tmp_path / f"run{len(extra)}{extra[0][7:10] if extra else ''}"
        s = run(composed([f"plans={manifest}", "method=external_validator", f"run_dir={run_dir}", "progress=false",
                          *extra]))
        recs = records(run_dir)
        assert s.done == len(known) == len(recs) > 500
        invalid = 0
        for ident, (task, plan) in known.items():
            r = recs[ident]
            valid, first = truth(task, plan)
            assert (r.valid, r.first_invalid_step) == (valid, first), ident
            assert r.valid == by_validate[ident]["valid"], ident  # ip-validate --batch agrees
            assert r.accepted == r.valid and r.first_rejected_step == r.first_invalid_step, (extra, ident)
            invalid += not valid
            for st in r.steps:
                if st.verdict is not None and st.applicable is not None:
                    assert st.verdict == st.applicable, (ident, st.index)
        assert 0 < invalid < len(known)
        row = s.rows[0]
        assert row.agree == row.plans == len(known) and row.false_accepts == row.false_rejects == 0


# ------------------------------------------------------------------------ scripted mistakes
def _accept_all(oracle):
    def answer(step, x):
        if step == "standard_validate":
            return {**oracle(step, x), "feasible": True, "reason": "ok"}
        if step == "check_goal":
            return {"goal_reached": True, "reason": "ok"}
        return oracle(step, x)
    return answer


def _reject_second_step(oracle):
    def answer(step, x):
        if step == "standard_validate":
            ok = current_tags().get("step_index") != 1  # the program tags each call with its step
            return {**oracle(step, x), "feasible": ok, "reason": "ok" if ok else "scripted rejection"}
        if step == "check_goal":
            return {"goal_reached": True, "reason": "ok"}
        return oracle(step, x)
    return answer


def test_a_model_that_accepts_everything(tmp_path):
    d, problems, manifest, known = blocksworld_corpus(tmp_path)
    s = run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={tmp_path / 'r'}", "progress=false"]),
            lm_factory=factory(_accept_all(oracle_for(d, problems))))
    recs = records(tmp_path / "r")
    want_fa = want_steps_fa = steps_ok = 0
    for ident, (task, plan) in known.items():
        valid, first = truth(task, plan)
        r = recs[ident]
        assert r.accepted is True and r.first_rejected_step is None and r.valid == valid
        assert all(st.verdict is True for st in r.steps) and len(r.steps) == len(plan)
        want_fa += not valid
        want_steps_fa += first is not None and first < len(plan)  # the first inapplicable step, accepted
        steps_ok += len(plan) if first is None or first == len(plan) else first
        assert r.lm_calls == len(plan) + 1  # one call per step and the goal check
    row = s.rows[0]
    assert (row.false_accepts, row.false_rejects, row.agree) == (want_fa, 0, len(known) - want_fa)
    from ip_runtime.report.verify import build_verify_report

    rep = build_verify_report(list(recs.values()))
    protocol, st = rep.steps[0]
    assert protocol == "effects" and rep.plans[0].protocol == "effects"
    assert (st.false_accept, st.true_reject, st.false_reject, st.true_accept) == (want_steps_fa, 0, 0, steps_ok)
    assert rep.plans[0].first_error_found == 0
    calls = [c for c in read_jsonl(tmp_path / "r" / "transcripts.jsonl")]
    assert len(calls) == sum(r.lm_calls for r in recs.values())
    assert {c["tags"]["episode"] for c in calls} == {r.key for r in recs.values()}


@pytest.mark.parametrize("all_steps", [False, True])
def test_a_model_that_rejects_the_second_step(tmp_path, all_steps):
    d, problems, manifest, known = blocksworld_corpus(tmp_path)
    s = run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={tmp_path / 'r'}", "progress=false",
                      f"verify.all_steps={str(all_steps).lower()}"]),
            lm_factory=factory(_reject_second_step(oracle_for(d, problems))))
    recs = records(tmp_path / "r")
    fa = fr = found = 0
    for ident, (task, plan) in known.items():
        valid, first = truth(task, plan)
        r = recs[ident]
        rejects = len(plan) > 1
        assert r.accepted is (not rejects) and r.first_rejected_step == (1 if rejects else None), ident
        judged = [st.index for st in r.steps if st.verdict is not None]
        assert judged == (list(range(len(plan))) if all_steps or not rejects else [0, 1]), ident
        assert r.goal_check is (True if all_steps or not rejects else None)
        fa += (not rejects) and not valid
        fr += rejects and valid
        found += (not valid) and rejects and first == 1
    row = s.rows[0]
    assert (row.false_accepts, row.false_rejects, row.first_error_found) == (fa, fr, found)
    assert fr > 0 and found > 0


def test_inverse_prompt_with_a_correct_model_agrees_with_the_simulator(tmp_path):
    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    s = run(composed([f"plans={manifest}", "method=inverse_prompt", f"run_dir={tmp_path / 'r'}", "progress=false"]),
            lm_factory=factory(oracle_for(d, problems)))
    recs = records(tmp_path / "r")
    assert len(recs) == len(known) and s.rows[0].agree == len(known)
    for ident, r in recs.items():
        assert r.first_rejected_step == r.first_invalid_step, ident
        for st in r.steps:
            if st.verdict is not None:  # the inverse steps' fields are recorded beside the truth
                assert st.inverse_action and st.inverted_state is not None and st.validator_state is not None


# ----------------------------------------------------------------------------------- resume
def test_resume_skips_done_plans_and_refuses_another_config(tmp_path):
    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    lines = manifest.read_text().splitlines(keepends=True)
    half = tmp_path / "half.jsonl"
    half.write_text("".join(lines[: len(lines) // 2]))
    run_dir = tmp_path / "r"
    calls = []

    def counting(step, x):
        calls.append(step)
        return _accept_all(oracle_for(d, problems))(step, x)

    s1 = run(composed([f"plans={half}", "method=self_correction", f"run_dir={run_dir}", "progress=false"]),
             lm_factory=factory(counting))
    first_calls = len(calls)
    s2 = run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={run_dir}", "progress=false"]),
             lm_factory=factory(counting))
    assert (s1.done, s2.done, s2.skipped) == (len(lines) // 2, len(lines) - len(lines) // 2, len(lines) // 2)
    keys = [r["key"] for r in read_jsonl(run_dir / "verifications.jsonl")]
    assert len(keys) == len(set(keys)) == len(lines)
    s3 = run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={run_dir}", "progress=false"]),
             lm_factory=factory(counting))
    assert s3.done == 0 and s3.skipped == len(lines) and len(calls) > first_calls
    n_calls = len(calls)
    with pytest.raises(InputError, match="another config"):
        run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={run_dir}", "progress=false",
                      "verify.claims=true"]), lm_factory=factory(counting))
    assert len(calls) == n_calls


def test_infrastructure_errors_are_judged_again_on_a_rerun(tmp_path):
    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    run_dir = tmp_path / "r"

    def down(step, x):
        raise ConnectionError("endpoint down")

    s1 = run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={run_dir}", "progress=false",
                       "lm.breaker=0"]), lm_factory=factory(down))  # the breaker would stop after 5 (below)
    assert s1.done == s1.infrastructure_errors == len(known)
    assert all(r.error.startswith("infrastructure error: ") and r.accepted is None for r in records(run_dir).values())
    s2 = run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={run_dir}", "progress=false"]),
             lm_factory=factory(_accept_all(oracle_for(d, problems))))
    assert s2.done == s2.retried == len(known) and s2.infrastructure_errors == 0
    assert all(r.error is None and r.accepted is True and r.retry == 1 for r in records(run_dir).values())


# -------------------------------------------------------------------------------- bad input
def _cli(args, cwd):
    return subprocess.run([str(BIN / "ip-verify"), *args], capture_output=True, text=True, cwd=cwd, env=ENV,
                          timeout=300)


@pytest.mark.parametrize("line, field", [
    ('{"id": "a", "domain": "blocksworld", "problem": "p.pddl"}', "plan, plan_text"),
    ('{"id": "a", "domain": "blocksworld", "problem": "missing.pddl", "plan_text": ""}', "problem"),
    ('{"id": "a", "domain": "blocksworld", "problem": "p.pddl", "plan_text": "(fly b1)"}', "plan_text"),
    ('{"id": "a", "domain": "blocksworld", "problem": "p.pddl", "plan_text": "", "colour": 1}', "'colour'"),
    ('{"id": "a", "domain": "nowhere/d.pddl", "problem": "p.pddl", "plan_text": ""}', "domain"),
    ('not json', "not a JSON line"),
    ('{"id": "a", "domain": "blocksworld", "problem": "p.pddl", "plan_text": "", "names": {"objects": [1]}}', "names"),
])
def test_a_bad_manifest_line_is_one_line_and_exit_2_before_any_model_call(tmp_path, line, field):
    d = load_domain("blocksworld")
    (tmp_path / "p.pddl").write_text(generate(d, 3, 1, seed=1)[0].pddl)
    good = '{"id": "ok", "domain": "blocksworld", "problem": "p.pddl", "plan_text": "(pickup b1)"}'
    manifest = tmp_path / "m.jsonl"
    manifest.write_text(good + "\n" + line + "\n")
    calls = []
    with pytest.raises(InputError) as exc:  # (an unknown action is bad input with verify.unreadable=error)
        run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={tmp_path / 'r'}", "progress=false",
                      "verify.unreadable=error"]), lm_factory=factory(lambda step, x: calls.append(step)))
    msg = str(exc.value)
    assert f"{manifest}:2: " in msg and field in msg and "\n" not in msg, msg
    assert calls == [] and not (tmp_path / "r" / "verifications.jsonl").exists()
    p = _cli([f"plans={manifest}", "method=external_validator", f"hydra.run.dir={tmp_path / 'c'}",
              "verify.unreadable=error"], tmp_path)
    assert p.returncode == 2 and p.stdout == ""
    errors = [ln for ln in p.stderr.splitlines() if "error" in ln]
    assert len(errors) == 1 and f"{manifest}:2: " in errors[0] and "Traceback" not in p.stderr, p.stderr


def test_cli_refusals_and_a_duplicate_id(tmp_path):
    d = load_domain("blocksworld")
    (tmp_path / "p.pddl").write_text(generate(d, 3, 1, seed=1)[0].pddl)
    m = tmp_path / "m.jsonl"
    m.write_text('{"id": "a", "domain": "blocksworld", "problem": "p.pddl", "plan_text": ""}\n' * 2)
    cases = [
        (["plans=" + str(m), "method=no_validator"], "method no_validator has no validator"),
        (["plans=" + str(m), "method=llm_plus_p"], "method llm_plus_p has no validator"),
        (["method=external_validator"], "plans: give plans="),
        (["plans=" + str(m), "method=external_validator", "verify.claims=recorded"], "needs plans=<ip-run run dir>"),
        (["plans=" + str(m), "method=external_validator", "verify.claims=bogus"], "verify.claims"),
        (["plans=" + str(m), "method=external_validator"], "m.jsonl:2: id: 'a' repeats line 1"),
        (["plans=" + str(tmp_path / "none.jsonl"), "method=external_validator"], "no such file"),
    ]
    for args, want in cases:
        p = _cli([*args, f"hydra.run.dir={tmp_path / 'c'}"], tmp_path)
        assert p.returncode == 2 and want in p.stderr and len(p.stderr.strip().splitlines()) == 1, (args, p.stderr)


def test_the_cli_judges_and_the_report_counts_match_the_records(tmp_path):
    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    run_dir = tmp_path / "r"
    p = _cli([f"plans={manifest}", "method=external_validator", f"hydra.run.dir={run_dir}", "progress=false"], tmp_path)
    assert p.returncode == 0, p.stderr
    assert (run_dir / ".hydra" / "config.yaml").is_file() and (run_dir / "view.html").is_file()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["done"] == len(known) and summary["rows"][0]["agree"] == len(known)
    rep = subprocess.run([str(BIN / "ip-report"), str(run_dir)], capture_output=True, text=True, env=ENV, timeout=300)
    assert rep.returncode == 0, rep.stderr
    assert "Plans: the validator against the simulator" in rep.stdout
    import csv

    rows = list(csv.DictReader((run_dir / "verify_plans.csv").open()))
    recs = records(run_dir)
    invalid = sum(not r.valid for r in recs.values())
    assert rows[0]["plans"] == str(len(recs)) and rows[0]["true_reject"] == str(invalid)
    assert rows[0]["false_accept"] == rows[0]["false_reject"] == "0"
    # the viewer shows each verified plan like an attempt, the validator beside the simulator
    page = (run_dir / "view.html").read_text()
    assert "Verified plans: the validator against the simulator" in page
    detail = (run_dir / "view_files" / "e" / "0.js").read_text()
    assert '"verification":{' in detail and '"applicable":' in detail


# ------------------------------------------------------------------------ run directories
def _bad_claims_planner(oracle):
    """A planner whose first attempt claims a wrong state at its second step (so the validator rejects it)."""
    def answer(step, x):
        out = oracle(step, x)
        if step == "plan_next" and len(x["previous_actions"]) == 1 and out["action"] != "(done)":
            out = {**out, "next_state": out["next_state"][:-1]}
        return out
    return answer


def test_a_run_directory_with_its_recorded_claims(tmp_path):
    from ip_runtime.run.job import run as run_episodes
    from ip_runtime.records.episode import read_records

    d = load_domain("blocksworld")
    problems = generate(d, 3, 2, seed=0)
    oracle = oracle_for(d, problems)
    ep_dir = tmp_path / "episodes"
    run_episodes(composed(["count=2", f"run_dir={ep_dir}", "method=inverse_prompt", "progress=false",
                           "max_refinements=2"], name="config"), lm_factory=factory(_bad_claims_planner(oracle)))
    episodes = list(read_records(ep_dir / "episodes.jsonl"))
    assert any(st.verdict is False for r in episodes for st in r.steps)
    v_dir = tmp_path / "v"
    run(composed([f"plans={ep_dir}", "method=inverse_prompt", f"run_dir={v_dir}", "progress=false",
                  "verify.claims=recorded", "verify.attempts=all", "verify.all_steps=true"]),
        lm_factory=factory(oracle))
    recs = records(v_dir)
    assert len(recs) == sum(r.attempts for r in episodes)
    for ep in episodes:
        for a in range(1, ep.attempts + 1):
            r = recs[f"{ep.key}#a{a}"]
            own = [st for st in ep.steps if st.attempt == a and st.action]
            assert [st.action for st in r.steps] == [st.action for st in own]
            # the same chain on the same inputs: the episode's verdicts, step by step
            assert [st.claimed_state for st in r.steps] == [st.claimed_state for st in own]
            assert [st.verdict for st in r.steps] == [st.verdict for st in own], (ep.key, a)
    final = tmp_path / "final"
    run(composed([f"plans={ep_dir}", "method=external_validator", f"run_dir={final}", "progress=false"]))
    fin = records(final)
    assert {r.id for r in fin.values()} == {ep.key for ep in episodes}
    for ep in episodes:
        assert fin[ep.key].plan == ep.plan and fin[ep.key].valid == ep.success


# ------------------------------------------------------------------------------- name maps
def test_a_benchmark_s_names_are_mapped_to_the_domain_s(tmp_path):
    d = load_domain("blocksworld")
    problems = generate(d, 3, 2, seed=3)
    colours = {"b1": "red", "b2": "blue", "b3": "orange"}
    actions = {"pickup": "attack", "putdown": "succumb", "stack": "overcome", "unstack": "feast"}
    rows, plain = [], []
    for p in problems:
        (tmp_path / f"{p.problem_id}.pddl").write_text(p.pddl)
        for k, plan in enumerate([list(p.plan), list(p.plan)[::-1], list(p.plan)[:-1]]):
            text = "\n".join(plan)
            obf = text
            for a, b in actions.items():
                obf = obf.replace(f"({a} ", f"({b.upper()} ")
            for a, b in colours.items():
                obf = obf.replace(f" {a}", f" {b}")
            base = {"domain": "blocksworld", "problem": f"{p.problem_id}.pddl"}
            plain.append({**base, "id": f"{p.problem_id}-{k}", "plan_text": text})
            rows.append({**base, "id": f"{p.problem_id}-{k}", "plan_text": obf,
                         **({"names": {"objects": {"orange": "b3"}}} if k == 0 else {})})
    names = tmp_path / "names.yaml"
    names.write_text("actions: {" + ", ".join(f"{b}: {a}" for a, b in actions.items()) + "}\n"
                     "objects: {red: b1, blue: b2, orange: b9}\n")  # the line's own map wins for orange
    (tmp_path / "obf.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (tmp_path / "plain.jsonl").write_text("".join(json.dumps(r) + "\n" for r in plain))
    with pytest.raises(InputError, match=r"obf.jsonl:2: plan_text.*unknown object 'b9'"):
        run(composed([f"plans={tmp_path / 'obf.jsonl'}", "method=external_validator", f"run_dir={tmp_path / 'x'}",
                      f"verify.names={names}", "progress=false", "verify.unreadable=error"]))
    rows = [{**r, "names": {"objects": {"orange": "b3"}}} for r in rows]
    (tmp_path / "obf.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    run(composed([f"plans={tmp_path / 'obf.jsonl'}", "method=external_validator", f"run_dir={tmp_path / 'o'}",
                  f"verify.names={names}", "progress=false"]))
    run(composed([f"plans={tmp_path / 'plain.jsonl'}", "method=external_validator", f"run_dir={tmp_path / 'p'}",
                  "progress=false"]))
    obf, pl = records(tmp_path / "o"), records(tmp_path / "p")
    assert {k: (r.plan, r.valid, r.accepted, r.first_invalid_step) for k, r in obf.items()} == \
        {k: (r.plan, r.valid, r.accepted, r.first_invalid_step) for k, r in pl.items()}
    assert all(r.names for r in obf.values()) and not any(r.names for r in pl.values())
    assert {r.valid for r in pl.values()} == {True, False}
    # ip-validate --batch reads the same format, a line's names included
    full = {"actions": {b: a for a, b in actions.items()}, "objects": {b: a for a, b in colours.items()}}
    (tmp_path / "own.jsonl").write_text("".join(json.dumps({**r, "names": full}) + "\n" for r in rows))
    out = tmp_path / "b.jsonl"
    with out.open("w") as fh:
        batch(str(tmp_path / "own.jsonl"), out=fh, err=open(os.devnull, "w"))
    got = {r["id"]: r for r in read_jsonl(out)}
    assert {k: (g["error"], g["valid"]) for k, g in got.items()} == {k: (None, r.valid) for k, r in pl.items()}


# ------------------------------------------------------------------- every method with a validator
VALIDATING = [m for m in METHODS
              if m not in ("no_validator",) and "steps: []" not in (CONF_DIR / "method" / f"{m}.yaml").read_text()]


@pytest.mark.parametrize("method", VALIDATING)
def test_every_method_with_a_validator_judges_plans(tmp_path, method):
    d = load_domain("blocksworld")
    problems = generate(d, 3, 1, seed=9)
    p = problems[0]
    (tmp_path / "p.pddl").write_text(p.pddl)
    plan = list(p.plan)
    plans = {"ref": plan, "reversed": plan[::-1], "short": plan[:-1]}
    (tmp_path / "m.jsonl").write_text("".join(
        json.dumps({"id": k, "domain": "blocksworld", "problem": "p.pddl", "plan_text": "\n".join(v)}) + "\n"
        for k, v in plans.items()))
    run(composed([f"plans={tmp_path / 'm.jsonl'}", f"method={method}", f"run_dir={tmp_path / 'r'}",
                  "progress=false"]), lm_factory=factory(oracle_for(d, problems)))
    recs = records(tmp_path / "r")
    task = p.task(d)
    for k, r in recs.items():  # a correct model (or the rule-based check) agrees with the simulator
        assert (r.valid, r.first_invalid_step) == truth(task, plans[k]) and r.error is None
        assert r.accepted == r.valid and r.first_rejected_step == r.first_invalid_step, (method, k)
        assert r.method == method


def test_browser_a_verified_plan_shows_like_an_attempt(tmp_path):
    from test_view import dump

    from ip_runtime.view import build_view

    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={tmp_path / 'r'}", "progress=false"]),
        lm_factory=factory(_accept_all(oracle_for(d, problems))))
    page = build_view([tmp_path / "r"])
    recs = list(records(tmp_path / "r").values())
    overview = dump(page)
    assert overview.by_class("t-verify-plans", "table") and overview.by_class("t-verify-steps", "table")
    from ip_runtime.view import collect

    data = collect([tmp_path / "r"])
    ep = next(e for e in data.episodes if not e.verification.valid and e.verification.first_invalid_step < len(e.record.plan))
    dom = dump(page, f"episode/{ep.index}")
    assert dom.by_id("episode")["data-key"] == ep.key == ep.verification.key
    assert len(dom.by_class("attempt")) == 1 and len(dom.by_class("step")) == len(ep.record.plan)
    assert len(dom.by_class("false-accept", "div")) == 1  # the first inapplicable step, accepted
    assert dom.by_id("final-plan") is not None and len(recs) == len(data.episodes)


def test_an_interrupt_keeps_every_judged_plan_and_a_rerun_finishes(tmp_path, monkeypatch):
    import ip_runtime.verify.job as job

    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=2)
    real, seen = job.judge_plan, []

    def interrupted(*args, **kwargs):
        if len(seen) == 50:
            raise KeyboardInterrupt
        seen.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(job, "judge_plan", interrupted)
    cfg = composed([f"plans={manifest}", "method=external_validator", f"run_dir={tmp_path / 'r'}", "progress=false"])
    with pytest.raises(KeyboardInterrupt):
        run(cfg)
    on_disk = [r["key"] for r in read_jsonl(tmp_path / "r" / "verifications.jsonl")]
    assert len(on_disk) == 50  # the batch waiting in memory was appended on the way out
    monkeypatch.setattr(job, "judge_plan", real)
    s = run(cfg)
    keys = [r["key"] for r in read_jsonl(tmp_path / "r" / "verifications.jsonl")]
    assert (s.skipped, s.done) == (50, len(known) - 50) and len(keys) == len(set(keys)) == len(known)


def test_a_step_the_problem_cannot_ground_makes_the_plan_invalid_there(tmp_path):
    d = load_domain("blocksworld")
    p = generate(d, 3, 1, seed=1)[0]
    (tmp_path / "p.pddl").write_text(p.pddl)
    plan = list(p.plan)
    lines = {"object": [plan[0], "(stack b9 b1)", *plan[1:]], "action": [plan[0], "(fly b1)"],
             "arity": ["(pickup b1 b2)"], "text": [plan[0], "unstack b1 from b2"]}
    (tmp_path / "m.jsonl").write_text("".join(
        json.dumps({"id": k, "domain": "blocksworld", "problem": "p.pddl", "plan_text": "\n".join(v)}) + "\n"
        for k, v in lines.items()))
    for method, extra in (("external_validator", []), ("self_correction", ["verify.all_steps=true"])):
        run_dir = tmp_path / method
        run(composed([f"plans={tmp_path / 'm.jsonl'}", f"method={method}", f"run_dir={run_dir}", "progress=false",
                      *extra]), lm_factory=factory(_accept_all(oracle_for(d, [p]))))
        for k, r in records(run_dir).items():
            at = len(lines[k]) - 1 if k in ("action", "text") else 1 if k == "object" else 0
            assert (r.valid, r.accepted, r.first_invalid_step, r.first_rejected_step) == (False, False, at, at), (k, r)
            assert r.plan == lines[k] and len(r.steps) == at + 1 and r.error is None
            bad = r.steps[at]
            assert bad.verdict is None and bad.parse_error and bad.applicable is False and bad.action == lines[k][at]
            assert all(st.verdict is True for st in r.steps[:at])
    out = tmp_path / "b.jsonl"
    with out.open("w") as fh:  # ip-validate --batch: bad input, line by line
        batch(str(tmp_path / "m.jsonl"), out=fh, err=open(os.devnull, "w"))
    assert all(row["valid"] is None and row["error"] for row in read_jsonl(out))


def test_a_sweep_over_the_claims_protocol_is_reported_per_protocol(tmp_path):
    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    for claims in ("effects", "true"):
        run(composed([f"plans={manifest}", "method=external_validator", f"run_dir={tmp_path / 'sweep' / claims}",
                      "progress=false", f"verify.claims={claims}"]))
    from ip_runtime.report.verify import build_verify_report, load_verifications

    recs = load_verifications([tmp_path / "sweep"])
    assert len(recs) == 2 * len(known)  # the same plans under two configs: both counted, apart
    rep = build_verify_report(recs)
    assert [(c.protocol, c.judged, c.accuracy.k) for c in rep.plans] == [("effects", len(known), len(known)),
                                                                           ("true", len(known), len(known))]


def test_workers_judge_every_plan_once(tmp_path):
    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    s = run(composed([f"plans={manifest}", "method=self_correction", f"run_dir={tmp_path / 'r'}", "progress=false",
                      "workers=4"]), lm_factory=factory(_accept_all(oracle_for(d, problems))))
    keys = [r["key"] for r in read_jsonl(tmp_path / "r" / "verifications.jsonl")]
    assert s.done == len(known) == len(keys) == len(set(keys))
    calls = list(read_jsonl(tmp_path / "r" / "transcripts.jsonl"))
    recs = records(tmp_path / "r")
    for r in recs.values():  # each plan's calls carry its own key, whatever thread made them
        assert sum(1 for c in calls if c["tags"]["episode"] == r.key) == r.lm_calls == len(r.plan) + 1


def test_an_endpoint_that_is_down_exits_3(tmp_path):
    import socket

    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)
    small = tmp_path / "small.jsonl"
    small.write_text("".join(manifest.read_text().splitlines(keepends=True)[:3]))
    with socket.socket() as sock:  # a loopback port nothing listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    p = _cli([f"plans={small}", "method=self_correction", "lm=vllm", f"lm.api_base=http://127.0.0.1:{port}/v1",
              "lm.num_retries=0", "lm.timeout_s=5", f"hydra.run.dir={tmp_path / 'r'}", "progress=false"], tmp_path)
    assert p.returncode == 3, p.stderr[-2000:]
    assert "all 3 plan(s) ended in an infrastructure error" in p.stderr
    recs = records(tmp_path / "r")
    assert len(recs) == 3 and all(r.error.startswith("infrastructure error: ") for r in recs.values())


# ------------------------------------------------------------- the job engine: breaker, retries, bugs
# ip-verify runs its plans through ip-run's job engine (`ip_runtime.jobs`): the same breaker, retry counter
# and superseded records, and the same line between an endpoint that failed and a bug


def _first_lines(manifest: Path, k: int, out: Path) -> Path:
    lines = manifest.read_text().splitlines(keepends=True)
    assert len(lines) >= k
    out.write_text("".join(lines[:k]))
    return out


def _loopback(api_base: str) -> list[str]:
    return ["lm=vllm", f"lm.api_base={api_base}", "lm.model=hosted_vllm/loopback", "lm.num_retries=0",
            "lm.timeout_s=8", "method=self_correction", "progress=false", "cache=false"]


@pytest.mark.parametrize("workers", [2, 8])
def test_a_dead_endpoint_stops_after_the_breaker(tmp_path, workers):
    from support.loopback import FlakyLLM, refused_api_base

    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=3)
    plans, breaker = _first_lines(manifest, 12, tmp_path / "twelve.jsonl"), 5  # lm.breaker's default
    run_dir = tmp_path / "r"
    p = _cli([f"plans={plans}", *_loopback(refused_api_base()), f"workers={workers}", f"hydra.run.dir={run_dir}"],
             tmp_path)
    assert p.returncode == 3, p.stderr[-2000:]
    assert "Traceback" not in p.stderr
    errors = [x for x in p.stderr.splitlines() if x.startswith("ip-verify: error:")]
    assert len(errors) == 1, p.stderr[-2000:]
    assert f"stopped: {breaker} consecutive plans ended in infrastructure errors (lm.breaker={breaker})" in errors[0]
    assert f"{12 - breaker} plan(s) not started" in errors[0]
    lines = list(read_jsonl(run_dir / "verifications.jsonl"))  # whatever workers, at most lm.breaker at once
    assert len(lines) == breaker and all(r["error"].startswith("infrastructure error: ") for r in lines)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert (summary["done"], summary["not_started"], summary["infrastructure_errors"]) == (breaker, 12 - breaker, breaker)
    # the endpoint is back at another address: the same command judges the rest and retries the five
    with FlakyLLM() as healthy:
        s = run(composed([f"plans={plans}", *_loopback(healthy.api_base), "workers=8", f"run_dir={run_dir}"]))
    assert (s.done, s.retried, s.skipped, s.stopped, s.infrastructure_errors) == (12, breaker, 0, None, 0)
    assert {r["retry"] for r in read_jsonl(run_dir / "verifications.jsonl")} == {0, 1}


def test_every_worker_judges_after_the_first_answered_call(tmp_path):
    """8 workers, lm.breaker=5: five plans start; once one request is answered, the other three start before
    any plan has been judged to its end (the breaker learns the endpoint is alive from that answer)."""
    import threading

    from support.loopback import FlakyLLM

    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=3)
    rows = [x for x in manifest.read_text().splitlines(keepends=True) if json.loads(x)["plan_text"].strip()]
    plans = tmp_path / "eight.jsonl"  # plans of one action or more: each makes two calls or more
    plans.write_text("".join(rows[:8]))
    args = [a for a in _loopback("") if not a.startswith(("lm.api_base=", "lm.timeout_s="))]
    out = {}
    with FlakyLLM() as srv:
        srv.hold()  # every request waits in the server until the test lets it through
        job = threading.Thread(target=lambda: out.update(s=run(composed(
            [f"plans={plans}", *args, f"lm.api_base={srv.api_base}", "lm.timeout_s=300", "workers=8",
             f"run_dir={tmp_path / 'r'}"]))), daemon=True)
        job.start()
        try:
            assert srv.wait_held(5, arrived=5, timeout=120), "five plans did not start"
            srv.allow(1)  # one answer; that plan's next request and three new plans' first ones arrive
            assert srv.wait_held(8, arrived=9, timeout=60), \
                f"{srv.requests} requests: the other plans waited for a plan to be judged"
        finally:
            srv.release()
            job.join(600)
    assert out["s"].done == 8 and out["s"].infrastructure_errors == 0


def test_a_flaky_endpoint_then_a_healthy_one_retries_every_infrastructure_error(tmp_path):
    from support.loopback import FlakyLLM

    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=3)
    plans = _first_lines(manifest, 8, tmp_path / "eight.jsonl")
    run_dir = tmp_path / "r"
    faults = ["429", "500", "reset", "truncate", "500"]  # each ends its plan (lm.num_retries=0)
    with FlakyLLM(script=list(faults)) as flaky:
        s1 = run(composed([f"plans={plans}", *_loopback(flaky.api_base), "workers=2", "lm.breaker=0",
                           f"run_dir={run_dir}"]))
        first_port = flaky.port
    assert (s1.done, s1.infrastructure_errors, s1.retried) == (8, len(faults), 0)
    broken = {r["key"] for r in read_jsonl(run_dir / "verifications.jsonl") if r["error"]}
    assert len(broken) == len(faults)
    assert all(r["error"].startswith("infrastructure error: ") and r["retry"] == 0
               for r in read_jsonl(run_dir / "verifications.jsonl") if r["error"])
    with FlakyLLM() as healthy:
        assert healthy.port != first_port
        s2 = run(composed([f"plans={plans}", *_loopback(healthy.api_base), "workers=2", "lm.breaker=0",
                           f"run_dir={run_dir}"]))
    assert (s2.done, s2.retried, s2.skipped, s2.infrastructure_errors, s2.superseded) == (
        len(faults), len(faults), 8 - len(faults), 0, len(faults))
    every = list(read_jsonl(run_dir / "verifications.jsonl"))
    assert len(every) == 8 + len(faults)  # nothing rewritten: the superseded records stay
    retried = [r for r in every if r["retry"]]
    assert {r["key"] for r in retried} == broken and all(r["retry"] == 1 and r["error"] is None for r in retried)
    latest = records(run_dir)
    assert len(latest) == 8 and all(r.error is None and r.accepted is not None for r in latest.values())


def test_a_bug_in_a_model_judged_plan_is_reported_not_retried(tmp_path, monkeypatch):
    import ip_runtime.verify.job as job

    d, problems, manifest, known = blocksworld_corpus(tmp_path, count=1)

    def bug(*args, **kwargs):
        raise TypeError("a bug, not the endpoint")

    monkeypatch.setattr(job, "judge_plan", bug)
    cfg = composed([f"plans={manifest}", "method=self_correction", f"run_dir={tmp_path / 'r'}", "progress=false"])
    s1 = run(cfg, lm_factory=factory(_accept_all(oracle_for(d, problems))))
    assert (s1.done, s1.infrastructure_errors, s1.stopped) == (len(known), 0, None)  # a bug trips no breaker
    recs = records(tmp_path / "r")
    assert all(r.error == "internal error: TypeError: a bug, not the endpoint" for r in recs.values())
    monkeypatch.setattr(job, "judge_plan", judge_plan_of_the_module())
    s2 = run(cfg, lm_factory=factory(_accept_all(oracle_for(d, problems))))
    assert (s2.done, s2.skipped) == (0, len(known))  # a result: never judged again


def judge_plan_of_the_module():
    from ip_runtime.verify.judge import judge_plan

    return judge_plan
