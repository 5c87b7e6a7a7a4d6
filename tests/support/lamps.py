"""A lamps domain whose smash loses what it deletes (an action without inverse), for the inverse-map, domain, program,
ip-validate and viewer tests: `LAMPS` and `PROBLEM`, written as a data-only folder (with a given domain.yaml) by
`lamps`; `Judge`, the oracle except that the planner's first smash claims a wrong state and the inverse and verdict
steps refuse to be asked about smash, so an accepted smash step was judged by the state check; `_episode`, one episode
of a method with it, returning the record, the transcript and the engines."""

from __future__ import annotations

from pathlib import Path

from ip_runtime.domains import load_domain
from ip_runtime.lm import read_transcript
from ip_runtime.planning.generators import read_problem_set
from ip_runtime.records.episode import read_jsonl
from ip_runtime.run.job import run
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
