"""What execution did (`execute=true`), in the episode record, the transcripts' tags and the viewer.

Runs go through `ip_runtime.run.job.run` with the scripted oracle of the tests (tests/support/scripted.py) and a
runtime that injects faults: the symbolic runtime (grasps slip and leave the state unchanged) and, kept to
one small problem, the PyBullet arm (a slipped grasp drops the block; frames saved into the run).
Every expectation is recomputed independently from the problem files, not read back from the code under test.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import pytest

from support.configs import composed
from support.scripted import oracle_factory
from test_run import independent_verdict
from test_view import dump

from ip_runtime.lm import read_transcript
from ip_runtime.records.episode import read_jsonl, read_records
from ip_runtime.run.job import run
from ip_runtime.sim.model import Task
from ip_runtime.view import align_calls, build_view, collect

SLIPPY = ["runtime.fault_rate=0.5", "runtime.fault_actions=[pickup,unstack]"]


@pytest.fixture(scope="module")
def symbolic_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One blocksworld episode executed on the symbolic runtime whose grasps slip half of the time."""
    out = tmp_path_factory.mktemp("exec-symbolic")
    cfg = composed(["count=1", "execute=true", "method=inverse_prompt", "max_refinements=10", *SLIPPY,
                    f"run_dir={out}"])
    run(cfg, lm_factory=oracle_factory("blocksworld"))
    return out


def _record(run_dir: Path) -> dict:
    (rec,) = list(read_jsonl(run_dir / "episodes.jsonl"))
    return rec


def test_symbolic_faults_are_recorded_step_by_step(symbolic_run: Path) -> None:
    rec = _record(symbolic_run)
    assert rec["error"] is None and rec["success"] == independent_verdict(symbolic_run, rec)
    ex = rec["execution"]
    assert ex["runtime"] == "symbolic" and ex["steps"]
    task = Task.load(symbolic_run / rec["domain_file"], symbolic_run / rec["problem_file"])
    assert ex["initial_state"] == sorted(task.init)
    # replay independently: the symbolic runtime applies an executed, fault-free action and leaves the
    # state as it was after a slip
    state, done = task.init, []
    faults = 0
    for k, st in enumerate(ex["steps"]):
        assert st["index"] == len(done), k
        a = task.parse_action(st["action"])
        if st["fault"]:
            faults += 1
            assert "slipped" in st["fault"] and st["executed"]
        elif st["executed"]:
            state = a.apply(state)
            done.append(st["action"])
        assert st["observed_state"] == sorted(state), k
        planned, observed = set(st["planned_state"]), set(st["observed_state"])
        assert st["missing"] == sorted(planned - observed) and st["extra"] == sorted(observed - planned)
        assert st["ok"] == (st["executed"] and not st["fault"] and planned == observed)
        if not st["ok"]:
            assert st["feedback"].startswith(("After executing", "Executing")) and st["action"] in st["feedback"]
            assert st["replan"] == st["attempt"] + 1 and ex["steps"][k + 1]["attempt"] == st["replan"]
        else:
            assert st["replan"] is None and st["feedback"] == ""
        assert st["frames"] == []
    assert faults >= 1, "the seeded runtime slipped at least once"
    assert sum(not s["ok"] for s in ex["steps"]) == rec["execution_replans"] == faults
    assert rec["plan"] == done  # the final plan is what was executed
    # a slipped pickup: the plan claimed (holding x), the world still has x where it was
    slip = next(s for s in ex["steps"] if s["fault"])
    assert slip["missing"] and slip["extra"]


def test_a_record_without_execution_still_reads(symbolic_run: Path, tmp_path: Path) -> None:
    rec = _record(symbolic_run)
    rec.pop("execution")
    (tmp_path / "episodes.jsonl").write_text(json.dumps(rec) + "\n")
    (old,) = list(read_records(tmp_path / "episodes.jsonl"))
    assert old.execution is None and old.execution_replans == rec["execution_replans"]


def test_every_call_names_its_attempt_and_step(symbolic_run: Path) -> None:
    rec = _record(symbolic_run)
    calls = read_transcript(symbolic_run / "transcripts.jsonl")
    steps = rec["steps"]
    for c in calls:
        tags = c["tags"]
        if tags["step"] == "translate":
            assert "attempt" not in tags and "step_index" not in tags
            continue
        assert 1 <= tags["attempt"] <= rec["attempts"], tags
    for s in steps:  # each step record has its planner call, answering with the step's action
        mine = [c for c in calls if c["tags"].get("attempt") == s["attempt"] and c["tags"].get("step_index") == s["index"]]
        planner = [c for c in mine if c["tags"]["step"] in ("plan_next", "replan_next")]
        assert len(planner) == 1 and json.loads(planner[0]["response"])["action"] == s["action"]
        assert len(mine) >= 2  # and its validator's call
    # the viewer ties calls to steps by these tags: every call with a step_index lands on that step's record
    ep = collect([symbolic_run]).episodes[0]
    where = align_calls(ep.record.steps, ep.calls)
    for c, w in zip(ep.calls, where):
        t = c["tags"]
        if w["step"] is not None:
            r = ep.record.steps[w["step"]]
            assert (r.attempt, r.index) == (t["attempt"], t["step_index"])
        assert w.get("exact") is True
        if t["step"] != "translate":
            assert w["attempt"] == t["attempt"]


def _timeline(dom) -> list[dict[str, str]]:
    return dom.by_class("exec-step", "tr")


def test_browser_shows_the_execution_timeline(symbolic_run: Path) -> None:
    page = build_view([symbolic_run])
    rec = _record(symbolic_run)
    dom = dump(page, "episode/0")
    rows = _timeline(dom)
    steps = rec["execution"]["steps"]
    assert len(rows) == len(steps) == int(dom.by_id("execution")["data-count"])
    for row, st in zip(rows, steps):
        assert row["data-action"] == st["action"]
        assert row["data-ok"] == ("true" if st["ok"] else "false")
        assert int(row["data-missing"]) == len(st["missing"]) and int(row["data-extra"]) == len(st["extra"])
        assert ("bad" in row["class"].split()) == (not st["ok"])
        assert row.get("data-replan", "") == (str(st["replan"]) if st["replan"] else "")
    # and the attempt that was executed says which feedback its execution sent to the next one
    assert len(dom.by_class("from-execution", "div")) == sum(1 for st in steps if st["replan"]) >= 1
    # calls grouped by attempt and step: one group per attempt, each step's calls under its own heading
    dom = dump(page, "episode/0/calls")
    groups = dom.by_class("call-attempt", "section")
    assert [int(g["data-attempt"]) for g in groups] == list(range(1, rec["attempts"] + 1))
    want = {(s["attempt"], s["index"]) for s in rec["steps"]}
    got = {(int(g["data-attempt"]), int(g["data-index"])) for g in dom.by_class("call-step", "div")}
    assert got == want


# ------------------------------------------------------------------------------------------------ the arm


@pytest.fixture(scope="module")
def arm_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    pytest.importorskip("pybullet", reason="the arm runtime needs pybullet")
    out = tmp_path_factory.mktemp("exec-arm")
    cfg = composed(["count=1", "runtime=pybullet", "runtime.grasp_fault_rate=0.5", "execute=true",
                    "method=external_validator", "max_refinements=10", f"run_dir={out}"])
    run(cfg, lm_factory=oracle_factory("blocksworld"))
    return out


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", path
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_arm_frames_are_saved_in_the_run_and_referenced(arm_run: Path) -> None:
    rec = _record(arm_run)
    ex = rec["execution"]
    assert rec["error"] is None and ex["runtime"] == "pybullet"
    assert rec["execution_replans"] >= 1 and any(s["fault"] for s in ex["steps"])
    refs = [ex["initial_frame"]] + [f for s in ex["steps"] for f in s["frames"]]
    executed = [s for s in ex["steps"] if s["executed"]]
    assert all(len(s["frames"]) == 1 for s in executed) and all(not s["frames"] for s in ex["steps"] if not s["executed"])
    on_disk = sorted(p.relative_to(arm_run).as_posix() for p in (arm_run / "frames").rglob("*.png"))
    assert sorted(refs) == on_disk and len(on_disk) == len(executed) + 1
    for f in refs:
        assert not Path(f).is_absolute() and f.startswith("frames/")
        assert _png_size(arm_run / f) == (160, 120)  # conf/runtime/pybullet.yaml's snapshot_size
    assert sum((arm_run / f).stat().st_size for f in refs) < 40_000 * len(refs)


def test_arm_page_references_existing_frames(arm_run: Path) -> None:
    rec = _record(arm_run)
    page = build_view([arm_run])
    detail = (arm_run / "view_files" / "e" / "0.js").read_text()
    dom = dump(page, "episode/0")
    imgs = [a for t, a in dom.elements if t == "img" and "frame" in a.get("class", "").split()]
    refs = [rec["execution"]["initial_frame"]] + [f for s in rec["execution"]["steps"] for f in s["frames"]]
    assert len(imgs) == len(refs)
    for img, ref in zip(imgs, refs):
        src = img["src"]
        assert not re.match(r"^[a-z]+:", src), src  # relative: the page opens from disk, moved or not
        assert (page.parent / src).resolve() == (arm_run / ref).resolve() and (page.parent / src).is_file()
        assert ref in detail


def test_sweep_page_elsewhere_still_finds_the_frames(arm_run: Path, tmp_path: Path) -> None:
    rec = _record(arm_run)
    page = build_view([arm_run], out=tmp_path / "elsewhere")
    dom = dump(page, "episode/0")
    imgs = [a["src"] for t, a in dom.elements if t == "img" and "frame" in a.get("class", "").split()]
    assert imgs and all((page.parent / s).is_file() for s in imgs)
    assert (page.parent / imgs[0]).resolve() == (arm_run / rec["execution"]["initial_frame"]).resolve()


def test_transcripts_without_the_tags_still_align_by_order(symbolic_run: Path) -> None:
    """A transcript written before the tags: the viewer falls back to the loop's order, and on this
    execution run (re-plans after slips included) that walk agrees with the tags wherever it names a step."""
    ep = collect([symbolic_run]).episodes[0]
    exact = align_calls(ep.record.steps, ep.calls)
    old = [{**c, "tags": {k: v for k, v in c["tags"].items() if k not in ("attempt", "step_index")}} for c in ep.calls]
    walked = align_calls(ep.record.steps, old)
    assert not any(w.get("exact") for w in walked) and all(w["exact"] for w in exact)
    assert [w["step"] for w in walked] == [w["step"] for w in exact]


def test_saving_frames_or_not_is_the_same_config() -> None:
    from ip_runtime.run.job import config_hash, settings_from

    def h(*extra: str) -> str:
        return config_hash(settings_from(composed(["runtime=pybullet", "execute=true", *extra])))

    assert h("runtime.frames=false") == h() == h("runtime.snapshot_size=[64,48]")  # a resumed run may toggle them
    assert h("runtime.grasp_fault_rate=0.5") != h()  # what happens on the arm is part of the config


def test_a_refused_action_is_recorded_with_its_unsatisfied_preconditions() -> None:
    from ip_runtime.domains import load_domain
    from ip_runtime.runtime.execution import executed_step
    from ip_runtime.planning.generators import generate
    from ip_runtime.runtime import SymbolicRuntime

    domain = load_domain("blocksworld")
    task = generate(domain, 3, 1, 0)[0].task(domain)
    rt = SymbolicRuntime()
    state = rt.reset(task)
    bad = next(a for a in task.ground_actions if not a.applicable(state))
    assert not bad.applicable(state)
    planned = bad.add | (state - bad.delete)
    st = executed_step(1, 0, bad, frozenset(planned), rt.execute(bad))
    assert not st.executed and not st.ok and st.fault == "" and st.frames == []
    assert st.unsatisfied == bad.unsatisfied(state) and st.unsatisfied
    assert st.observed_state == sorted(state) and set(st.missing) == set(planned) - state
