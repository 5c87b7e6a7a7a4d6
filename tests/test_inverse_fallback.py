"""Actions without an inverse: the derived map says so (and why), and the inverse-prompt method falls back
to what its YAML declares (`no_inverse`), recorded in episodes.jsonl and the transcripts.

The domain is a small one written for the test: `smash` breaks a lamp and switches it off, whether or not it
was on, so the state before a smash cannot be recovered from the state after it.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ip_runtime.cli.run import CONF_DIR
from ip_runtime.domains import NoInverseError, load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.generators import read_problem_set
from ip_runtime.lm import read_transcript
from ip_runtime.records.episode import read_jsonl
from ip_runtime.run.job import run
from ip_runtime.sim.checks import check_inverse_map, require_inverse_map, sample_states
from pipelines.config import MethodConfig, load_method
from support.configs import composed
from support.scripted import Oracle, oracle_for, scripted_lm

LAMPS = """
(define (domain lamps)
  (:requirements :strips :typing :negative-preconditions)
  (:types lamp)
  (:constants master - lamp)
  (:predicates (on ?l - lamp) (broken ?l - lamp))
  (:action switch-on :parameters (?l - lamp)
    :precondition (and (not (on ?l)) (not (broken ?l)) (on master)) :effect (on ?l))
  (:action switch-off :parameters (?l - lamp) :precondition (on ?l) :effect (not (on ?l)))
  (:action smash :parameters (?l - lamp) :precondition (not (broken ?l)) :effect (and (broken ?l) (not (on ?l)))))
"""
PROBLEM = ("(define (problem a) (:domain lamps) (:objects x y - lamp) (:init (on master) (on y))"
           " (:goal (and (on x) (broken y))))")


def lamps(tmp_path: Path, yaml_text: str = "name: lamps\n") -> Path:
    folder = tmp_path / "lamps"
    folder.mkdir(exist_ok=True)
    (folder / "domain.pddl").write_text(LAMPS)
    (folder / "domain.yaml").write_text(yaml_text)
    (folder / "a.pddl").write_text(PROBLEM)
    from ip_runtime.domains import _load

    _load.cache_clear()
    return folder


# ------------------------------------------------------------------------------------------ the map
def test_an_action_that_loses_what_it_deletes_has_no_inverse(tmp_path):
    d = load_domain(lamps(tmp_path))
    (p,) = read_problem_set(d, d.folder)
    task = p.task(d)
    e = d.inverse_entries["smash"]
    assert e.kind == "none" and not e.exists and e.checked > 0
    # the reason names the atom and shows two sampled states smash takes to one state
    assert e.reason.startswith("smash deletes (on ?l) without requiring it: whether it held before is lost")
    assert "not injective: (smash " in e.reason and "\n" not in e.reason
    assert d.no_inverse("smash") == e.reason and d.no_inverse("switch-on") is None
    # the other actions keep theirs and the map holds for them
    assert d.inverse_entries["switch-on"].kind == "derived"
    assert check_inverse_map(d, task, sample_states(task, walks=20, length=30, seed=5)) == []
    require_inverse_map(d, task)
    with pytest.raises(NoInverseError, match=r"inverse\.smash: the action has no inverse: smash deletes"):
        d.inverse(task.parse_action("(smash x)"))
    assert "smash" not in d.inverse_actions
    line = next(x for x in d.inverse_descriptions() if x.startswith("(smash"))
    assert line == "(smash ?l) has no inverse: smash deletes (on ?l) without requiring it: whether it held before is lost"


def test_an_action_whose_precondition_fixes_what_it_deletes_keeps_its_virtual_inverse(tmp_path):
    # the same smash, requiring the lamp to be on: the state before is known, so a virtual inverse is exact
    folder = lamps(tmp_path)
    pddl = LAMPS.replace(":precondition (not (broken ?l)) :effect (and (broken ?l)",
                         ":precondition (and (on ?l) (not (broken ?l))) :effect (and (broken ?l)")
    assert pddl != LAMPS
    (folder / "domain.pddl").write_text(pddl)
    d = load_domain(folder)
    (p,) = read_problem_set(d, folder)
    e = d.inverse_entries["smash"]
    assert (e.kind, e.action, e.exact) == ("virtual", "undo-smash", True) and e.checked > 0
    task = p.task(d)
    assert check_inverse_map(d, task, sample_states(task, walks=20, length=30, seed=6)) == []


def test_declared_without_inverse_in_domain_yaml(tmp_path):
    d = load_domain(lamps(tmp_path, 'name: lamps\ninverse:\n  switch-off: none\n  smash: {none: "breaks it"}\n'))
    assert d.no_inverse("switch-off") == "declared in domain.yaml" and d.no_inverse("smash") == "breaks it"
    (p,) = read_problem_set(d, d.folder)
    require_inverse_map(d, p.task(d))
    assert d.inverse_entries["switch-on"].kind == "derived"
    with pytest.raises(InputError, match=r"inverse\.smash: .*unknown key|inverse\.smash"):
        load_domain(lamps(tmp_path, "name: lamps\ninverse:\n  smash: {nothing: 1}\n"))


def test_inverse_map_command_prints_the_reason_and_pastes_back(tmp_path, capsys):
    from ip_runtime.cli.validate import main

    import yaml

    folder = lamps(tmp_path)
    assert main(["--inverse-map", str(folder)]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("  smash:"))
    assert line.startswith('  smash: {none: "smash deletes (on ?l) without requiring it')
    assert "# no inverse (checked on " in line
    spec = yaml.safe_load((folder / "domain.yaml").read_text())
    spec.update(yaml.safe_load(out))
    (folder / "domain.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    from ip_runtime.domains import _load

    _load.cache_clear()
    d = load_domain(folder)
    assert not d.needs_derivation and d.no_inverse("smash").startswith("smash deletes (on ?l)")
    assert main(["--inverse-map", str(folder)]) == 0
    again = capsys.readouterr().out
    assert line.split("  #")[0] in again and "# no inverse (declared in domain.yaml)" in again


# --------------------------------------------------------------------------------------- the method
def test_the_fallback_is_declared_and_checked_at_load():
    ip = load_method(CONF_DIR / "method" / "inverse_prompt.yaml")
    assert ip.uses_inverse and ip.fallback_mode == "state_check"
    assert [e.alias for e in ip.fallback_entries] == ["verify_state", "verdict_state"]
    fused = MethodConfig(name="f", steps=["inverse_validate", "check_goal"])
    assert fused.fallback_mode == "reject" and fused.fallback_entries == []
    assert MethodConfig(name="f", steps=["inverse_validate", "check_goal"], no_state_check="skip").fallback_mode == "skip"
    listed = MethodConfig(name="f", steps=["inverse_validate", "check_goal"], no_inverse=["verify_state", "verdict_state"])
    assert listed.fallback_mode == "steps" and [e.alias for e in listed.fallback_entries] == ["verify_state", "verdict_state"]
    assert not MethodConfig(name="s", steps=["standard_validate", "check_goal"]).uses_inverse


@pytest.mark.parametrize("value, step, field", [
    (["verdict_computed"], "verdict_computed", "'difference'"),
    (["verify_state", "invert_action", "verdict_state"], "invert_action", "'inverses'"),
    (["verify_state"], "verify_state", "'feasible'"),
    (["verdict_state"], "verdict_state", "'state_correct'"),
])
def test_a_misdeclared_fallback_is_one_line_naming_file_step_and_field(tmp_path, value, step, field):
    path = tmp_path / "broken.yaml"
    path.write_text(f"name: broken\nsteps: [verify_state, invert_action, diff_states, verdict, check_goal]\n"
                    f"no_inverse: {json.dumps(value)}\n")
    with pytest.raises(InputError) as ei:
        load_method(path)
    msg = str(ei.value)
    assert "\n" not in msg and f"no_inverse: step {step}" in msg and field in msg, msg


@pytest.mark.parametrize("line, expected", [
    ("no_inverse: accept", "no_inverse: expected state_check, reject, skip or a list of steps, got 'accept'"),
    ("no_state_check: accept", "broken.yaml: no_state_check: Input should be 'reject' or 'skip'"),
])
def test_an_unknown_fallback_value_is_one_line(tmp_path, line, expected):
    path = tmp_path / "broken.yaml"
    path.write_text(f"name: broken\nsteps: [verify_state, invert_action, diff_states, verdict, check_goal]\n{line}\n")
    with pytest.raises(InputError) as ei:
        load_method(path)
    msg = str(ei.value)
    assert "\n" not in msg and expected in msg, msg


def test_a_misdeclared_fallback_stops_ip_run_in_one_line(tmp_path):
    import os
    import subprocess
    import sys

    p = subprocess.run([str(Path(sys.executable).parent / "ip-run"), "method.no_inverse=[verify_state]",
                        f"hydra.run.dir={tmp_path / 'run'}"], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"})
    err = p.stderr.strip()
    assert p.returncode == 2 and err.count("\n") == 0, p.stderr
    assert "conf/method/inverse_prompt.yaml: no_inverse: step verify_state: the fallback must end in a step " \
           "that writes 'feasible' (e.g. verdict_state)" in err
    assert not (tmp_path / "run" / "episodes.jsonl").exists()


# -------------------------------------------------------------------------------------- the episode
class Judge:
    """The oracle, except that the planner's first smash claims a wrong state (the lamp not broken), the
    inverse steps refuse to be asked about smash, and the model verdict rejects everything it is asked about
    smash: a smash step accepted can only have been judged by the state check."""

    def __init__(self, oracle: Oracle) -> None:
        self.oracle = oracle
        self.lied = False

    def __call__(self, step: str, x: dict):
        out = self.oracle(step, x)
        if step in ("invert_action", "inverse_validate") and str(x.get("action", "")).startswith("(smash"):
            raise AssertionError(f"{step} asked about an action without inverse: {x}")
        if step == "verdict" and "(smash" in str(x.get("action")):
            raise AssertionError("the model verdict asked about smash")
        if step in ("plan_next", "replan_next") and out["action"].startswith("(smash") and not self.lied:
            self.lied = True
            out = {**out, "next_state": [a for a in out["next_state"] if not a.startswith("(broken")]}
        return out


def _episode(tmp_path: Path, folder: Path, method: str, *extra: str):
    d = load_domain(folder)
    problems = read_problem_set(d, folder)
    judge = Judge(oracle_for(d, problems))
    run_dir = tmp_path / f"run-{method}-{len(extra)}"
    cfg = composed([f"domain.path={folder}", f"problems={folder}", f"method={method}", "progress=false",
                    f"run_dir={run_dir}", "cache=false", *extra])
    engines = []

    def factory(writer):
        lm, eng = scripted_lm(judge, writer)
        engines.append(eng)
        return lm

    run(cfg, lm_factory=factory)
    (rec,) = list(read_jsonl(run_dir / "episodes.jsonl"))
    return rec, read_transcript(run_dir / "transcripts.jsonl"), engines


def test_state_check_fallback_in_the_records_and_transcripts(tmp_path):
    folder = lamps(tmp_path)
    rec, calls, _ = _episode(tmp_path, folder, "inverse_prompt")
    assert rec["error"] is None and rec["success"] is True
    smash = [s for s in rec["steps"] if s["action"].startswith("(smash")]
    assert len(smash) == 2  # the first claim was wrong
    reason = load_domain(folder).no_inverse("smash")
    for s in smash:
        assert s["no_inverse"] == reason and s["fallback"] == "state_check"
        assert s["inverse_action"] is None and s["difference"] is None
    wrong, right = smash
    # the wrong claim is caught by the state check (no silent accept), the right one accepted by it
    assert wrong["verdict"] is False and wrong["validator_state_correct"] is False and wrong["applicable"] is True
    assert "claimed state is wrong" in wrong["reason"] and "(broken y)" in wrong["feedback"]
    assert right["verdict"] is True and right["validator_state_correct"] is True
    others = [s for s in rec["steps"] if not s["action"].startswith("(smash")]
    assert others and all(s["no_inverse"] is None and s["fallback"] is None and s["inverse_action"] for s in others)
    # transcripts: the smash steps' calls are the state check, tagged as the fallback
    tagged = [c for c in calls if (c.get("tags") or {}).get("no_inverse")]
    assert tagged and {c["tags"]["step"] for c in tagged} == {"verify_state"}
    assert {c["tags"]["no_inverse"] for c in tagged} == {"state_check"}
    assert len(tagged) == 2


@pytest.mark.parametrize("override, verdict, mode", [
    ("method.no_inverse=reject", False, "reject"),
    ("method.no_inverse=skip", True, "skip"),
])
def test_reject_and_skip_are_recorded(tmp_path, override, verdict, mode):
    folder = lamps(tmp_path)
    rec, calls, engines = _episode(tmp_path, folder, "inverse_prompt", override, "max_refinements=1")
    assert rec["error"] is None
    smash = [s for s in rec["steps"] if s["action"].startswith("(smash")]
    assert smash and all(s["fallback"] == mode and s["verdict"] is verdict and s["no_inverse"] for s in smash)
    asked = [(step, x.get("action")) for eng in engines for step, x, _ in eng.calls if step != "plan_next"]
    assert asked and not [a for a in asked if str(a[1]).startswith("(smash")]  # no model call judged a smash
    assert not [c for c in calls if (c.get("tags") or {}).get("no_inverse")]
    if mode == "reject":
        assert rec["success"] is False and "this method rejects such steps" in smash[0]["feedback"]
        assert rec["validator_accepted"] is False
    else:
        assert smash[0]["reason"].startswith("accepted unchecked: smash has no inverse")
        assert smash[0]["applicable"] is True and smash[0]["claimed_state_correct"] is False  # the lie went through


def test_fused_method_without_state_check_rejects_and_says_why(tmp_path):
    """`no_inverse: state_check` in a method with no step that writes state_correct: `no_state_check` decides
    (the shipped fused ablation declares its own fallback, [verify_state, verdict_state], tested below)."""
    folder = lamps(tmp_path)
    rec, _, _ = _episode(tmp_path, folder, "inverse_prompt_fused", "max_refinements=1", "method.no_inverse=state_check")
    smash = [s for s in rec["steps"] if s["action"].startswith("(smash")]
    assert smash and all(s["fallback"] == "reject" and s["verdict"] is False for s in smash)
    assert "no state check to fall back on (no_state_check)" in smash[0]["reason"]
    assert rec["success"] is False and rec["error"] is None


def test_shipped_fused_method_judges_a_step_without_inverse_by_the_state_check(tmp_path):
    folder = lamps(tmp_path)
    rec, _, _ = _episode(tmp_path, folder, "inverse_prompt_fused", "max_refinements=1")
    smash = [s for s in rec["steps"] if s["action"].startswith("(smash")]
    assert smash and all(s["fallback"] == "steps" and s["no_inverse"] for s in smash), [s["fallback"] for s in smash]
    assert all(s["verdict"] is s["validator_state_correct"] is s["claimed_state_correct"] for s in smash)  # the scripted model judges right


def test_the_viewer_step_card_says_no_inverse_and_how_the_step_was_judged(tmp_path):
    import shutil
    import subprocess

    from ip_runtime.view import build_view

    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        pytest.skip("no chromium on PATH (scripts/setup.sh installs Debian's package as root)")
    folder = lamps(tmp_path)
    rec, _, _ = _episode(tmp_path, folder, "inverse_prompt")
    page = build_view([tmp_path / "run-inverse_prompt-0"])
    proc = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                           "--no-first-run", "--user-data-dir=" + str(tmp_path / ".chromium-profile"),
                           "--virtual-time-budget=4000", "--dump-dom", page.resolve().as_uri() + "#episode/0"],
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    html = proc.stdout
    assert 'data-view="episode"' in html and 'data-ready="1"' in html
    reason = load_domain(folder).no_inverse("smash")
    smash = [s for s in rec["steps"] if s["action"].startswith("(smash")]
    assert len(smash) == 2
    assert html.count("none: " + reason[:40]) == 2  # the inverse row of each smash card
    assert html.count(" — judged by the state check alone") == 2
