"""LLM+P as a method (conf/method/llm_plus_p.yaml): the model translates, a classical planner plans on the
translation, the simulator judges on the true problem; and every method on LLM+P's six published domains.

The scripted models answer the translation step (the truth, or the truth with a mistake) and, for the
other methods, each planning step from a plan of the true problem; nothing here reads the planner's
answer before the scorer does.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import pytest
import yaml

from ip_runtime.cli.run import CONF_DIR
from ip_runtime.domains import load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.fast_downward import fd_version
from ip_runtime.planning.generators import generate, read_problem_set
from ip_runtime.planning.planner import BUILTIN
from ip_runtime.records.episode import EpisodeRecord, read_jsonl
from ip_runtime.report.tables import METHOD_LABELS, build_report
from ip_runtime.report.render import render_markdown
from ip_runtime.run.job import run
from pipelines.config import load_method
from support.configs import composed
from support.scripted import Oracle, oracle_for, scripted_lm

DATA = Path(__file__).resolve().parent / "data" / "llmpddl"
LLMPDDL = ["barman", "floortile", "grippers", "storage", "termes", "tyreworld"]


class Mistaken(Oracle):
    """The oracle, but its translation leaves out one initial atom (a translation error)."""

    def __call__(self, step, x):
        out = super().__call__(step, x)
        if step == "translate":
            out["init"] = out["init"][1:]
        return out


def _records(run_dir: Path) -> list[dict]:
    recs = list(read_jsonl(run_dir / "episodes.jsonl"))
    for r in recs:
        EpisodeRecord.model_validate(r)
    return recs


# ------------------------------------------------------------------------------------------ the method
def test_the_method_is_yaml_with_a_classical_planning_step():
    m = load_method(CONF_DIR / "method" / "llm_plus_p.yaml")
    assert m.plan_mode == "classical" and not m.has_validator and m.entries == ()
    assert METHOD_LABELS["llm_plus_p"] == "LLM+P"


def test_a_validator_with_a_classical_planner_is_refused(tmp_path):
    f = tmp_path / "llm_plus_p_checked.yaml"
    f.write_text("name: llm_plus_p_checked\nplan_mode: classical\nsteps: [check_goal]\n")
    with pytest.raises(InputError, match="plan_mode: classical takes no validator steps"):
        load_method(f)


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


# --------------------------------------------------------------------- LLM+P's six published domains
class PlanOracle(Oracle):
    """The oracle, with each planning step answered from a plan of the true problem (the planning steps
    of `Oracle` search optimally from every state, which takes minutes on barman): the plan's next action
    when the state is on the plan, else "(done)"."""

    def __init__(self, domain, problems):
        super().__init__(domain, {p.text: p.task(domain) for p in problems})
        self.next: dict[tuple[frozenset, frozenset], tuple[str, list[str]]] = {}  # (goal, state) -> step
        for p in problems:  # termes' p01 and p02 start in the same state: the goal tells them apart
            task = p.task(domain)
            goal = frozenset(task.goal_list())
            actions = [task.parse_action(a) for a in p.plan or ()]
            states = task.simulate(actions).states
            for a, before, after in zip(actions, states, states[1:]):
                self.next[(goal, before)] = (str(a), sorted(after))

    def __call__(self, step, x):
        goal = frozenset(x.get("goal") or ())
        if step in ("plan_next", "replan_next"):
            state = frozenset(x["current_state"])
            action, after = self.next.get((goal, state), ("(done)", sorted(state)))
            return {"action": action, "next_state": after}
        if step in ("plan_whole", "replan_whole"):
            state, out = frozenset(x["current_state"]), []
            while (goal, state) in self.next and len(out) < 500:
                action, after = self.next[(goal, state)]
                out.append({"action": action, "state": after})
                state = frozenset(after)
            return {"plan": out}
        return super().__call__(step, x)


@pytest.mark.parametrize("name", LLMPDDL)
def test_every_method_records_an_episode_per_problem(tmp_path, name, methods):
    """Every method on p01 of the published domain (a domain.yaml holding only the name), and LLM+P on
    p01 and p02. 2-problem runs of every method are measured by hand (README, docs/domains.md)."""
    folder = DATA / name
    assert list(yaml.safe_load((folder / "domain.yaml").read_text())) == ["name"]
    d = load_domain(folder)
    problems = read_problem_set(d, folder, planner=None)
    one = tmp_path / "p01"
    one.mkdir()
    for f in folder.glob("p01.*"):
        shutil.copy(f, one / f.name)
    for method in methods:
        sets = [(folder, problems)] if method == "llm_plus_p" else [(one, problems[:1])]
        for where, ps in sets:
            run_dir = tmp_path / f"run-{method}-{where.name}"
            cfg = composed([f"domain.path={folder}", f"problems={where}", f"method={method}", "progress=false",
                            f"run_dir={run_dir}", "cache=false", "max_refinements=1"])
            run(cfg, lm_factory=lambda w, ps=ps: scripted_lm(PlanOracle(d, ps), w)[0])
            recs = _records(run_dir)
            assert [r["problem_id"] for r in recs] == [p.problem_id for p in ps], method
            for r, p in zip(recs, ps):
                assert not (r["error"] or "").startswith("infrastructure"), (method, r["error"])
                assert r["translation_ok"] is True, method
                assert r["reference_plan_length"] == p.reference_length
                # a right plan at every step: every method succeeds, except where it declares that it rejects
                # a step it cannot check (an action with no inverse in a method without a state check)
                declared = any(st.get("fallback") == "reject" and st.get("verdict") is False for st in r["steps"])
                if p.plan is not None and not declared:
                    assert r["success"], (method, p.problem_id, r["error"], r["plan"][:5])
                if method == "llm_plus_p":
                    assert r["planner_status"] == "solved" and r["success"], (p.problem_id, r["planner_run"])
