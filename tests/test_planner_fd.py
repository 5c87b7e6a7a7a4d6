"""Reference plans: Fast Downward (up-fast-downward) beside the built-in optimal A*, and how one is chosen.

Fast Downward runs as a child process in a temporary directory, in its own process group; these tests
check its four outcomes (solved, unsolvable, timeout, error) on real PDDL, that nothing is left behind
(no directory, no process), and the planner choice of `planner.kind` (conf/config.yaml).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import pytest

from ip_runtime.planning import fast_downward
from ip_runtime.domains import load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.fast_downward import fd_plan, fd_version
from ip_runtime.planning.generators import generate, read_problem_set, write_problem_set
from ip_runtime.sim.plans import read_plan
from ip_runtime.planning.planner import BUILTIN, default_planner, plan_task
from ip_runtime.sim.model import ProblemModel

DATA = Path(__file__).resolve().parent / "data" / "llmpddl"
BIN = Path(sys.executable).parent
LAMPS = """(define (domain lamps)
  (:requirements :strips :typing)
  (:types lamp)
  (:predicates (on ?l - lamp) (broken ?l - lamp))
  (:action switch-on :parameters (?l - lamp) :precondition (and) :effect (on ?l)))
"""
NEVER = "(define (problem a) (:domain lamps) (:objects x - lamp) (:init) (:goal (and (on x) (broken x))))\n"


def planner(**kw):
    return default_planner().model_copy(update=kw)


def text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


@pytest.fixture
def private_tmp(tmp_path, monkeypatch):
    """Fast Downward's temporary directories go under tmp_path, so the test can see that none is left."""
    base = tmp_path / "tmp"
    base.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(base))
    return base


def _processes_mentioning(needle: str) -> list[str]:
    out = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if needle in cmd:
            out.append(f"{pid}: {cmd}")
    return out


def test_installed_and_versioned():
    assert fast_downward.fd_available()
    assert fd_version().count(".") == 1  # e.g. 26.6


def test_solved_plan_is_valid_and_nothing_is_left(private_tmp):
    d = DATA / "barman"
    res = fd_plan(text(d / "domain.pddl"), text(d / "p01.pddl"), time_limit_s=30)
    assert res.status == "solved" and res.alias == "lama-first" and res.plan and res.cost == len(res.plan)
    assert res.planner == f"fast-downward {fd_version()} lama-first"
    dom = load_domain(d)
    task = dom.task(ProblemModel.load(d / "p01.pddl"))
    trace = task.simulate([task.parse_action(a) for a in res.plan])
    assert trace.ok and task.is_goal(trace.final)
    assert list(private_tmp.iterdir()) == []


def test_unsolvable(private_tmp):
    res = fd_plan(LAMPS, NEVER, time_limit_s=30)
    assert (res.status, res.plan) == ("unsolvable", None) and "unsolvable" in res.message
    assert list(private_tmp.iterdir()) == []


def test_timeout_kills_the_process_group(private_tmp):
    d = DATA / "barman"  # optimal planning of barman p01 takes far longer than a second
    res = fd_plan(text(d / "domain.pddl"), text(d / "p01.pddl"), time_limit_s=1, alias="seq-opt-lmcut")
    assert res.status == "timeout" and res.plan is None
    assert "no plan within 1 s (planner.time_limit_s)" in res.message and "\n" not in res.message
    assert res.seconds < 1 + fast_downward.GRACE_S + 5
    assert list(private_tmp.iterdir()) == []
    assert _processes_mentioning(str(private_tmp)) == []  # driver, translator and search are gone


def test_stop_all_kills_planners_running_in_threads(private_tmp):
    import threading

    d = DATA / "barman"
    out = {}
    worker = threading.Thread(target=lambda: out.update(res=fd_plan(
        text(d / "domain.pddl"), text(d / "p01.pddl"), time_limit_s=300, alias="seq-opt-lmcut")))
    worker.start()
    deadline = time.monotonic() + 60
    while not fast_downward._RUNNING and worker.is_alive() and time.monotonic() < deadline:
        time.sleep(0.01)  # until the planner has started
    assert fast_downward._RUNNING
    fast_downward.stop_all()  # what an interrupted caller does (generators._plan_all on Ctrl-C)
    worker.join(timeout=30)
    assert not worker.is_alive()
    assert out["res"].status == "error" and out["res"].message == "fast-downward: stopped (killed)"
    assert list(private_tmp.iterdir()) == [] and _processes_mentioning(str(private_tmp)) == []


def test_input_it_refuses_is_one_line(private_tmp):
    d = DATA / "tyreworld"  # the tools are named in the domain's actions but declared in the problems only
    res = fd_plan(text(d / "domain.pddl"), text(d / "p01.pddl"), time_limit_s=30)
    assert res.status == "error" and res.exit_code == 31
    assert res.message.startswith("fast-downward: exit code 31") and "wrench" in res.message
    assert "\n" not in res.message and len(res.message) <= fast_downward.MAX_MESSAGE
    assert list(private_tmp.iterdir()) == []


def test_constants_only_the_problems_declare_are_handed_over_as_constants():
    # tyreworld as published: Fast Downward refuses the files as they are (above); the planner hands it the
    # tools as domain constants, and the simulator accepts the plan on the problem as published
    d = DATA / "tyreworld"
    dom = load_domain(d)
    task = dom.task(ProblemModel.load(d / "p02.pddl"))
    res = plan_task(task, text(d / "domain.pddl"), text(d / "p02.pddl"), planner(kind="fast_downward"))
    assert res.solved and res.planner.endswith("lama-first") and len(res.actions) > 100
    trace = task.simulate(list(res.actions))
    assert trace.ok and task.is_goal(trace.final)


def test_not_installed(monkeypatch):
    monkeypatch.setattr(fast_downward, "fd_driver", lambda: None)
    res = fd_plan(LAMPS, NEVER, time_limit_s=1)
    assert res.status == "error" and "not installed" in res.message
    d = load_domain("blocksworld")
    (p,) = generate(d, 3, 1, seed=0)
    task = p.task(d)
    # auto falls back to the built-in search; fast_downward is refused in one line
    assert plan_task(task, "", p.pddl, planner(kind="auto", builtin_max_actions=0)).planner == BUILTIN
    with pytest.raises(InputError, match="planner.kind: fast_downward, but Fast Downward is not installed"):
        plan_task(task, "", p.pddl, planner(kind="fast_downward"))


# ------------------------------------------------------------------------------------------- choice
def test_auto_uses_the_builtin_search_for_small_problems_and_fast_downward_for_large_ones():
    bw = load_domain("blocksworld")
    problems = generate(bw, 4, 3, seed=0)
    assert all(p.planner == BUILTIN for p in problems)  # the paper's domains: optimal plans, as before
    barman = load_domain(DATA / "barman")
    (p1, _) = read_problem_set(barman, DATA / "barman")
    assert p1.planner == f"fast-downward {fd_version()} lama-first" and p1.reference_length > 0
    assert p1.plan_comment == f"; planner: fast-downward {fd_version()} lama-first, {p1.reference_length} steps"


def test_kinds_and_optimal_alias():
    d = load_domain("gripper")
    (p,) = generate(d, 3, 1, seed=2)
    task = p.task(d)
    dtext = d.pddl_path.read_text()
    builtin = plan_task(task, dtext, p.pddl, planner(kind="builtin"))
    assert builtin.planner == BUILTIN and builtin.optimal and len(builtin.actions) == len(p.plan)
    fd = plan_task(task, dtext, p.pddl, planner(kind="fast_downward"))
    assert fd.planner.endswith("lama-first") and not fd.optimal and fd.actions
    opt = plan_task(task, dtext, p.pddl, planner(kind="fast_downward", optimal=True))
    assert opt.planner.endswith("seq-opt-lmcut") and opt.optimal and len(opt.actions) == len(builtin.actions)
    assert opt.comment().startswith(f"; planner: fast-downward {fd_version()} seq-opt-lmcut, {len(opt.actions)} steps")


def test_fast_downward_refusal_falls_back_to_the_builtin_search(monkeypatch):
    # Fast Downward 26.6 refuses the published tyreworld (tests/data/llmpddl: "Undefined object", exit 31,
    # test_input_it_refuses_is_one_line); here its answer is replayed on a problem the built-in search solves
    refusal = fd_plan(text(DATA / "tyreworld" / "domain.pddl"), text(DATA / "tyreworld" / "p01.pddl"), time_limit_s=30)
    assert refusal.status == "error"
    monkeypatch.setattr(fast_downward, "fd_plan", lambda *a, **k: refusal)
    d = load_domain("blocksworld")
    (p,) = generate(d, 3, 1, seed=4)
    task = p.task(d)
    res = plan_task(task, "", p.pddl, planner(kind="auto", builtin_max_actions=0))
    assert res.planner == BUILTIN and res.solved and res.optimal and len(res.actions) == len(p.plan)
    strict = plan_task(task, "", p.pddl, planner(kind="fast_downward"))
    assert strict.status == "error" and not strict.solved and "exit code 31" in strict.message


def test_no_plan_within_the_limit_leaves_the_problem_without_one(tmp_path):
    src = DATA / "barman"
    folder = tmp_path / "barman"
    folder.mkdir()
    for f in ("domain.pddl", "domain.yaml", "p01.pddl", "p01.nl"):
        shutil.copy(src / f, folder / f)
    d = load_domain(folder)
    (p,) = read_problem_set(d, folder, planner=planner(kind="fast_downward", alias="seq-opt-lmcut", time_limit_s=1))
    assert p.plan is None and p.planner is None and p.steps_hint == p.length_hint > 0


# ---------------------------------------------------------------------------------- the problem set
def test_plan_files_name_their_planner_and_read_back(tmp_path):
    d = load_domain("blocksworld")
    problems = generate(d, 3, 2, seed=0)
    out = write_problem_set(d, problems, tmp_path / "set")
    for p in problems:
        lines = (out / f"{p.problem_id}.plan").read_text().splitlines()
        assert lines[0] == f"; planner: {BUILTIN}, {len(p.plan)} steps" and tuple(lines[1:]) == p.plan
        task = p.task(d)
        assert tuple(str(a) for a in read_plan(task, out / f"{p.problem_id}.plan")) == p.plan
    again = read_problem_set(d, out)  # read back, each plan keeps the planner its first line names
    assert [q.planner for q in again] == [BUILTIN, BUILTIN] and [q.plan for q in again] == [p.plan for p in problems]
    (out / "p01.plan").write_text("\n".join(problems[0].plan) + "\n")  # a plan of unknown origin
    assert read_problem_set(d, out)[0].planner == "given"


def test_ip_generate_planner_overrides(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parent.parent)}
    out = subprocess.run([str(BIN / "ip-generate"), "domain=gripper", "n=3", "count=2", f"out={tmp_path / 's'}",
                          "planner.kind=fast_downward", "planner.time_limit_s=20"],
                         capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    assert f"planner: fast-downward {fd_version()} lama-first" in out.stdout
    assert (tmp_path / "s" / "p01.plan").read_text().startswith(f"; planner: fast-downward {fd_version()} lama-first")
    bad = subprocess.run([str(BIN / "ip-generate"), "planner.kind=fastest"], capture_output=True, text=True,
                         timeout=120, env=env)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "planner.kind" in bad.stderr
    unknown = subprocess.run([str(BIN / "ip-generate"), "planner.limit=3"], capture_output=True, text=True,
                             timeout=120, env=env)
    assert unknown.returncode == 2 and "unknown key 'planner.limit'" in unknown.stderr
