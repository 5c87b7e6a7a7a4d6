"""Experiments are config: every experiment file composes, every point of its sweep is a valid run
config, and a joblib multirun of the smoke experiment completes and reports."""

from __future__ import annotations

import importlib.util
import itertools
import os
import subprocess
import sys
from pathlib import Path

import pytest
from netutil import NO_LOOPBACK, loopback_ok
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

from ip_runtime.records.episode import read_jsonl
from ip_runtime.run.job import settings_from
from support.configs import composed
from support.loopback import LoopbackLLM

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf"
EXPERIMENTS = sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))
LAUNCHERS = sorted(p.stem for p in (CONF / "hydra" / "launcher").glob("*.yaml"))
BIN = Path(sys.executable).parent


def exp(name: str) -> str:
    return f"experiment={name}"


def _validate(cfg) -> None:
    job = OmegaConf.to_container(cfg, resolve=False)
    job.pop("hydra", None)
    settings_from(OmegaConf.create(job))


def sweep_points(params: dict[str, str]) -> list[list[str]]:
    """The jobs Hydra's basic sweeper makes of `hydra.sweeper.params`: the product of every value list."""
    parsed = OverridesParser.create().parse_overrides([f"{k}={v}" for k, v in params.items()])
    lists = [[f"{o.key_or_group}={v}" for v in o.sweep_string_iterator()] if o.is_sweep_override()
             else [o.input_line] for o in parsed]
    return [list(p) for p in itertools.product(*lists)]


def test_experiment_is_a_defaults_entry() -> None:
    assert composed(["experiment=smoke"], hydra=True).count == 1


def test_there_are_experiments() -> None:
    assert {"paper", "paper_gpt4o_mini", "paper_gemini", "smoke"} <= set(EXPERIMENTS)


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_file_starts_with_its_command(name: str) -> None:
    lines = (CONF / "experiment" / f"{name}.yaml").read_text().splitlines()
    assert lines[0] == "# @package _global_"  # Hydra reads the package only from the first lines
    assert lines[1].startswith("# ip-run ") and f"experiment={name}" in lines[1], lines[1]


@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_composes_at_every_sweep_point(name: str) -> None:
    cfg = composed([exp(name)], hydra=True)
    _validate(cfg)
    params = OmegaConf.to_container(cfg.hydra.sweeper.params) or {}
    points = sweep_points(params) if params else [[]]
    for point in points:
        job = composed([exp(name), *point], hydra=True)
        _validate(job)
        for ov in point:  # the swept value reached the job config
            key, value = ov.split("=", 1)
            node = OmegaConf.select(job, key)
            got = node.name if OmegaConf.is_dict(node) else node
            assert str(got) == value, (name, ov, got)


def test_paper_protocol() -> None:
    cfg = composed([exp("paper")], hydra=True)
    assert (cfg.count, cfg.seed, cfg.max_refinements) == (20, 0, 10)
    points = sweep_points(OmegaConf.to_container(cfg.hydra.sweeper.params))
    assert len(points) == 3 * 2 * 4
    assert {p[2] for p in points} == {f"method={m}" for m in
                                      ("no_validator", "external_validator", "self_correction", "inverse_prompt")}

    gpt = composed([exp("paper_gpt4o_mini")], hydra=True)
    assert (gpt.lm.name, gpt.schedule.name, gpt.count) == ("openai", "gpt4o_mini", 20)
    assert gpt.schedule.translation.start == 0 and gpt.schedule.planning.cap == pytest.approx(0.4)

    gem = composed([exp("paper_gemini")], hydra=True)
    assert (gem.lm.name, gem.schedule.name, gem.count) == ("gemini", "gemini", 20)
    assert gem.schedule.translation.start == 1
    assert (gem.schedule.planning.start, gem.schedule.planning.step, gem.schedule.planning.cap) == \
        pytest.approx((1.0, 0.1, 1.4))
    assert gem.schedule.validation.start == 2

    # the command line still wins over the experiment
    assert composed([exp("paper"), "lm=openai", "count=3"], hydra=True).count == 3


def test_smoke_is_small() -> None:
    cfg = composed([exp("smoke")], hydra=True)
    points = sweep_points(OmegaConf.to_container(cfg.hydra.sweeper.params))
    assert len(points) == 4 and cfg.count == 1


@pytest.mark.parametrize("launcher", LAUNCHERS)
def test_launcher_config_composes(launcher: str) -> None:
    if launcher.startswith(("slurm", "submitit")) and importlib.util.find_spec("hydra_plugins.hydra_submitit_launcher") is None:
        pytest.skip('needs the Submitit launcher: pip install -e ".[submitit]"')
    cfg = composed([exp("paper"), f"hydra/launcher={launcher}"], hydra=True)
    assert cfg.hydra.launcher._target_


def test_joblib_multirun_then_report(tmp_path: Path) -> None:
    sweep = tmp_path / "sweep"
    env = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
    with LoopbackLLM(delay_s=0.0, max_requests=2000, lifetime_s=300) as srv:
        proc = subprocess.run(
            [str(BIN / "ip-run"), "-m", exp("smoke"), "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
             "lm=vllm", f"lm.api_base={srv.api_base}", "lm.num_retries=0", "cache=false", "progress=false",
             "translate=false", f"hydra.sweep.dir={sweep}"],
            capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    files = sorted(sweep.rglob("episodes.jsonl"))
    cells = {f.parent.relative_to(sweep).as_posix() for f in files}
    assert cells == {"blocksworld-n3/no_validator", "blocksworld-n3/inverse_prompt",
                     "ballmoving-n3/no_validator", "ballmoving-n3/inverse_prompt"}
    assert all(len(list(read_jsonl(f))) == 1 for f in files)

    out = tmp_path / "report"
    rep = subprocess.run([str(BIN / "ip-report"), str(sweep), "--out", str(out), "-q"],
                         capture_output=True, text=True, timeout=600, env=env)
    assert rep.returncode == 0, rep.stderr
    for name in ("report.md", "table1.csv", "table2.csv", "steps.csv", "cost.csv"):
        assert (out / name).is_file()
    assert (out / "attempts.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    md = (out / "report.md").read_text()
    assert "ballmoving N=3" in md and "blocksworld N=3" in md and "InversePrompt" in md


@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
def test_workers_run_episodes_at_once(tmp_path: Path) -> None:
    """8 workers keep 8 requests in flight at once, and every episode is recorded once.

    Nothing here is timed, so a busy machine cannot fail it: the server holds the first requests until 8
    are in flight at once (then answers everything at once); if the workers did not overlap, 8 would
    never be in flight and the test fails when the wait gives up. The speed-up itself (6.3-6.5x against a
    0.25 s endpoint, where the episodes' lengths allow 7.2x) is measured by benchmarks/bench_harness.py.
    """
    import threading
    import time

    from ip_runtime.run.job import run

    run_dir = tmp_path / "w8"
    # the breaker is off: until a call is answered it lets at most lm.breaker (5) start (tests/test_campaign.py),
    # and here no call is answered before 8 are in flight
    with LoopbackLLM(delay_s=0.0, max_requests=1000, lifetime_s=900, hold=lambda body: True) as srv:

        def release_when_8_wait() -> None:
            deadline = time.monotonic() + 300  # bounds a broken run only: the wait ends at the event
            while srv.concurrent < 8 and time.monotonic() < deadline:
                time.sleep(0.01)
            srv.release()

        releaser = threading.Thread(target=release_when_8_wait, daemon=True)
        releaser.start()
        job = composed(["lm=vllm", f"lm.api_base={srv.api_base}", "method=no_validator", "count=8", "workers=8",
                        "translate=false", "cache=false", "progress=false", f"run_dir={run_dir}", "lm.breaker=0"],
                       hydra=True)
        summary = run(job)
        releaser.join()
        assert summary.done == 8
        assert srv.max_concurrent == 8  # one request per worker at once: no more (none lost), no fewer
    keys = [r["key"] for r in read_jsonl(run_dir / "episodes.jsonl")]
    assert len(keys) == 8 and len(set(keys)) == 8
