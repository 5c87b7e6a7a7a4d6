"""The PyBullet arm runtime: reference plans executed by the Panda are perceived as the simulator says."""

from __future__ import annotations

import os
import struct
import zlib
from pathlib import Path

import pytest

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
pytest.importorskip("pybullet", reason="the arm runtime needs pybullet")

from ip_runtime.domains import load_domain  # noqa: E402
from ip_runtime.core.errors import InputError  # noqa: E402
from ip_runtime.planning.generators import generate  # noqa: E402
from ip_runtime.runtime.base import build_runtime  # noqa: E402
from ip_runtime.runtime.pybullet_runtime import PyBulletRuntime  # noqa: E402
from ip_runtime.runtime.pybullet_world import write_png  # noqa: E402

CONF = Path(__file__).resolve().parent.parent / "conf" / "runtime" / "pybullet.yaml"


@pytest.fixture(scope="module")
def blocks():
    return load_domain("blocksworld")


@pytest.fixture
def runtime():
    rt = PyBulletRuntime(seed=0)
    yield rt
    rt.close()


def _execute(rt, task, plan):
    """Run a plan on the runtime and the simulator side by side; per step (perceived, symbolic, obs)."""
    sym = rt.reset(task)
    assert sym == task.init, sorted(sym ^ task.init)
    rows = []
    for text in plan:
        ga = task.parse_action(text)
        sym = ga.apply(sym)
        obs = rt.execute(ga)
        rows.append((obs.state, sym, obs))
    return rows


@pytest.mark.parametrize("n,index", [(3, 0), (3, 1), (4, 0), (4, 2)])
def test_reference_plan_is_perceived_like_the_simulator(blocks, runtime, n, index):
    problem = generate(blocks, n, index + 1, seed=7)[index]
    task = problem.task(blocks)
    rows = _execute(runtime, task, problem.plan)
    for step, (perceived, symbolic, obs) in enumerate(rows, 1):
        assert obs.executed and not obs.fault
        assert perceived == symbolic, (step, sorted(perceived - symbolic), sorted(symbolic - perceived))
        assert max(obs.info["ee_error_mm"]) < 3.0
    final = rows[-1][0]
    assert final == task.run([task.parse_action(a) for a in problem.plan])[-1][1]
    assert task.is_goal(final)


def test_infeasible_action_is_refused_without_moving_anything(blocks, runtime):
    # a problem whose start has a tower, so some block is covered
    for problem in generate(blocks, 3, 10, seed=3):
        task = problem.task(blocks)
        covered = sorted(b for b in task.objects_of("block") if f"(clear {b})" not in task.init)
        if covered:
            break
    else:  # pragma: no cover - generator always yields towers within ten cases
        pytest.skip("no start state with a covered block")
    state = runtime.reset(task)
    w = runtime.world
    before = {b: w.pose(body)[0] for b, body in runtime.scene.body.items()}
    ee_before = w.ee()
    steps_before = w.steps
    obs = runtime.execute(task.ground("pickup", [covered[0]]))
    assert not obs.executed
    assert f"(clear {covered[0]})" in obs.info["unsatisfied"]
    assert obs.state == state
    assert w.steps == steps_before  # no simulation step, let alone a motion
    assert w.ee() == ee_before
    assert {b: w.pose(body)[0] for b, body in runtime.scene.body.items()} == before


def test_grasp_fault_is_observable(blocks):
    problem = next(p for p in generate(blocks, 3, 10, seed=1) if p.plan[0].startswith("(pickup"))
    task = problem.task(blocks)
    with PyBulletRuntime(seed=0, grasp_fault_rate=1.0) as rt:
        rt.reset(task)
        ga = task.parse_action(problem.plan[0])
        obs = rt.execute(ga)
    planned = ga.apply(task.init)
    assert obs.executed and "slipped" in obs.fault
    assert obs.state != planned
    ob = ga.args[0]
    assert f"(holding {ob})" not in obs.state and "(arm-empty)" in obs.state


def test_same_seed_same_perceived_states(blocks):
    problem = generate(blocks, 4, 1, seed=11)[0]
    task = problem.task(blocks)
    runs = []
    for _ in range(2):
        with PyBulletRuntime(seed=5, grasp_fault_rate=0.5) as rt:
            rows = _execute(rt, task, problem.plan[:5])
            poses = [rt.world.pose(b)[0] for b in rt.scene.body.values()]
        runs.append(([(r[0], r[2].fault) for r in rows], poses))
    assert runs[0] == runs[1]


def test_build_runtime_from_the_config_file(tmp_path, blocks):
    yaml = pytest.importorskip("yaml")
    cfg = yaml.safe_load(CONF.read_text())
    cfg["snapshot_dir"] = str(tmp_path)
    cfg["snapshot_size"] = [64, 48]
    rt = build_runtime(cfg, seed=3)
    try:
        assert isinstance(rt, PyBulletRuntime) and rt.seed == 3 and rt.name == "pybullet"
        problem = generate(blocks, 3, 1, seed=0)[0]
        task = problem.task(blocks)
        rt.reset(task)
        rt.execute(task.parse_action(problem.plan[0]))
    finally:
        rt.close()
    frames = sorted(tmp_path.rglob("*.png"))
    assert len(frames) == 2
    data = frames[1].read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert struct.unpack(">II", data[16:24]) == (64, 48)


def test_png_writer_round_trip(tmp_path):
    rows = b"".join(b"\x00" + bytes([x * 40, 0, 255 - x * 40]) * 1 for x in range(3))  # 1 px wide, 3 rows
    path = tmp_path / "x.png"
    write_png(path, 1, 3, rows)
    data = path.read_bytes()
    idat = data.index(b"IDAT")
    length = struct.unpack(">I", data[idat - 4 : idat])[0]
    assert zlib.decompress(data[idat + 4 : idat + 4 + length]) == rows


def test_bad_settings_are_input_errors():
    with pytest.raises(InputError, match="grasp_fault_rate"):
        PyBulletRuntime(grasp_fault_rate=1.5)
    with pytest.raises(InputError, match="time_step"):
        PyBulletRuntime(time_step=0)
    with pytest.raises(InputError, match="reset"):
        PyBulletRuntime().execute(None)  # type: ignore[arg-type]


@pytest.mark.parametrize("domain", ["ballmoving", "cooking"])
def test_other_domains_follow_the_simulator(domain):
    d = load_domain(domain)
    problem = generate(d, 3, 1, seed=2)[0]
    task = problem.task(d)
    with PyBulletRuntime(seed=0) as rt:
        rows = _execute(rt, task, problem.plan)
    for step, (perceived, symbolic, obs) in enumerate(rows, 1):
        assert obs.executed and not obs.fault
        assert perceived == symbolic, (step, sorted(perceived - symbolic), sorted(symbolic - perceived))
    assert task.is_goal(rows[-1][0])


def test_unsupported_domain_is_an_input_error():
    from types import SimpleNamespace

    fake = SimpleNamespace(domain=SimpleNamespace(name="sokoban"))
    with PyBulletRuntime() as rt, pytest.raises(InputError, match="runtime=pybullet supports: blocksworld"):
        rt.reset(fake)  # type: ignore[arg-type]
