"""`pipelines.classical`: LLM+P's classical planning step, with a scripted model: the model only translates, the planner
(the built-in optimal search on a small problem) plans on the translation and its run is recorded, each planned step
labelled, and a translation error (a missing initial atom) is told from a planning error (a Fast Downward timeout)."""

from __future__ import annotations

import os
import shutil

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.configs import composed
from support.llmpddl import DATA
from support.records import _records
from support.scripted import Oracle, oracle_for, scripted_lm

from ip_runtime.domains import load_domain
from ip_runtime.planning.fast_downward import fd_version
from ip_runtime.planning.generators import generate, read_problem_set
from ip_runtime.planning.planner import BUILTIN
from ip_runtime.records.episode import EpisodeRecord
from ip_runtime.report.render import render_markdown
from ip_runtime.report.tables import build_report
from ip_runtime.run.job import run


class Mistaken(Oracle):
    """The oracle, but its translation leaves out one initial atom (a translation error)."""

    def __call__(self, step, x):
        out = super().__call__(step, x)
        if step == "translate":
            out["init"] = out["init"][1:]
        return out

def test_translate_plan_judge(tmp_path):
    d = load_domain("blocksworld")
    problems = generate(d, 4, 2, seed=0)
    oracle = oracle_for(d, problems)
    lm = {}

    def factory(writer):
        lm["lm"], lm["engine"] = scripted_lm(oracle, writer)
        return lm["lm"]

    cfg = composed(["method=llm_plus_p", "n=4", "count=2", f"run_dir={tmp_path}", "progress=false", "cache=false"])
    summary = run(cfg, lm_factory=factory)
    recs = _records(tmp_path)
    assert summary.rows[0].success_rate == 1.0 and len(recs) == 2
    assert {step for step, _, _ in lm["engine"].calls} == {"translate"}  # the model only translates
    for r, p in zip(recs, problems):
        assert r["success"] and r["translation_ok"] is True and r["planner_status"] == "solved"
        assert r["attempts"] == 1 and r["validator_accepted"] is None and r["error"] is None
        assert r["planner_run"]["planner"] == BUILTIN  # a small translated problem: the built-in optimal search
        assert len(r["plan"]) == len(p.plan) == r["reference_plan_length"]
        assert r["reference_planner"] == BUILTIN
        # each planned step is recorded with the state the translation reaches, labelled by the scorer
        assert [s["action"] for s in r["steps"]] == r["plan"]
        assert all(s["applicable"] and s["claimed_state_correct"] for s in r["steps"])
    report = render_markdown(build_report([EpisodeRecord.model_validate(r) for r in recs], [str(tmp_path)]), image=None)
    assert "LLM+P" in report

def test_a_translation_error_is_told_from_a_planning_error(tmp_path):
    d = load_domain("blocksworld")
    problems = generate(d, 3, 1, seed=1)
    tasks = {p.text: p.task(d) for p in problems}
    # a translation error: one initial atom missing; the planner plans on what it was given
    cfg = composed(["method=llm_plus_p", "count=1", "seed=1", f"run_dir={tmp_path / 'wrong'}", "progress=false",
                    "cache=false"])
    run(cfg, lm_factory=lambda w: scripted_lm(Mistaken(d, tasks), w)[0])
    (r,) = _records(tmp_path / "wrong")
    assert r["translation_ok"] is False and not r["success"]
    assert r["planner_status"] in ("solved", "unsolvable")
    # a planning error: the translation is right, the planner gets no time to finish
    src = DATA / "barman"
    folder = tmp_path / "barman"
    folder.mkdir()
    for f in ("domain.pddl", "domain.yaml", "p01.pddl", "p01.nl"):
        shutil.copy(src / f, folder / f)
    bd = load_domain(folder)
    bp = read_problem_set(bd, folder)
    cfg = composed(["method=llm_plus_p", f"domain.path={folder}", f"problems={folder}", "progress=false",
                    f"run_dir={tmp_path / 'slow'}", "cache=false", "planner.kind=fast_downward",
                    "planner.optimal=true", "planner.time_limit_s=1"])
    run(cfg, lm_factory=lambda w: scripted_lm(oracle_for(bd, bp), w)[0])
    (r,) = _records(tmp_path / "slow")
    assert r["translation_ok"] is True and r["planner_status"] == "timeout" and not r["success"]
    assert r["plan"] == [] and r["error"].startswith("planner: timeout: fast-downward: no plan within 1 s")
    assert r["planner_run"]["planner"] == f"fast-downward {fd_version()} seq-opt-lmcut"
    # its reference plan came from the same planner settings: none within 1 s either
    assert r["reference_plan_length"] is None and r["reference_planner"] is None
