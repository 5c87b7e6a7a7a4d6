"""The shipped experiment and launcher configs: every experiment file names its command in its first lines, composes,
and gives a valid run config at every point of its sweep; the paper protocols (embedded model, GPT-4o mini, Gemini) and
the smoke protocol have the documented sizes and schedules, the command line still wins over an experiment, and every
launcher config composes."""

from __future__ import annotations

import importlib.util
import itertools

import pytest
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf
from support.configs import REPO_ROOT, composed
from support.experiments import exp

from ip_runtime.run.job import settings_from

REPO = REPO_ROOT

CONF = REPO / "conf"

EXPERIMENTS = sorted(p.stem for p in (CONF / "experiment").glob("*.yaml"))

LAUNCHERS = sorted(p.stem for p in (CONF / "hydra" / "launcher").glob("*.yaml"))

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

@pytest.mark.slow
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
