"""`ip_runtime.optimize.config`: ip-optimize's settings validated from conf/optimize.yaml (ip-run's own keys dropped, a
step alias resolved, the output path derived), bad values refused naming the key, the optimizer's requirements checked
(a reflection model by a known name, the optional packages); problems drawn outside ip-run's evaluation set, split into
train and dev, and the reflection model built or handed over."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import importlib.util
from pathlib import Path

import pytest
from omegaconf import OmegaConf
from support.configs import composed
from support.scripted import scripted_lm

from ip_runtime.core.errors import InputError
from ip_runtime.domains import load_domain
from ip_runtime.lm import TranscriptWriter
from ip_runtime.optimize.config import (
    OPTIMIZERS,
    OptimizeConfig,
    check_optimizer,
    draw_problems,
    problem_key,
    reflection_lm,
    settings_from,
    split_problems,
)
from ip_runtime.planning.generators import generate

DOMAIN = load_domain("blocksworld")


@pytest.fixture(scope="module")
def base() -> dict:
    """conf/optimize.yaml composed once, as plain values (each test changes its copy)."""
    return OmegaConf.to_container(composed([], "optimize"), resolve=True)


def settings(base: dict, **changes) -> OptimizeConfig:
    return settings_from({**base, **changes})


# -------------------------------------------------------------------------------------------- settings
def test_the_shipped_settings_validate_without_ip_runs_own_keys(base):
    assert {"problems", "workers", "run_dir", "retry_errors"} <= set(base)  # config.yaml brings them along
    s = settings(base)
    assert (s.target, s.step, s.optimizer, s.n, s.count, s.seed, s.per_problem, s.dev_fraction) == (
        "step", "verify_state", "bootstrap", 3, 8, 1, 4, 0.5)
    assert (s.exclude_seed, s.exclude_count, s.reflection_lm, s.budget, s.max_metric_calls, s.out) == (
        0, 20, None, "light", None, None)
    assert not any(hasattr(s, k) for k in ("problems", "workers", "run_dir", "retry_errors"))
    assert OPTIMIZERS == ("bootstrap", "gepa", "mipro")


def test_a_step_alias_is_resolved_to_its_step(base):
    assert settings(base, step="verify").step == "verify_state"
    assert settings(base, step="plan").step == "plan_next"


def test_the_output_path_names_domain_size_step_or_method_optimizer_and_seed(base):
    assert settings(base).out_path == Path("outputs/optimize/blocksworld-n3-verify_state-bootstrap-s1.json")
    assert settings(base, target="program", n=4, seed=7).out_path == Path(
        "outputs/optimize/blocksworld-n4-inverse_prompt-bootstrap-s7.json")
    assert settings(base, out="/tmp/ip.json").out_path == Path("/tmp/ip.json")


@pytest.mark.parametrize("changes, message", [
    ({"count": 1}, "config: count: Input should be greater than or equal to 2"),
    ({"dev_fraction": 1.0}, "config: dev_fraction: Input should be less than 1"),
    ({"dev_fraction": 0}, "config: dev_fraction: Input should be greater than 0"),
    ({"target": "prompt"}, "config: target: Input should be 'step' or 'program'"),
    ({"budget": "huge"}, "config: budget: Input should be 'light', 'medium' or 'heavy'"),
    ({"max_metric_calls": 0}, "config: max_metric_calls: Input should be greater than or equal to 1"),
    ({"temperature": -0.1}, "config: temperature: Input should be greater than or equal to 0"),
    ({"per_problem": 0}, "config: per_problem: Input should be greater than or equal to 1"),
])
def test_a_bad_value_is_refused_naming_the_key(base, changes, message):
    with pytest.raises(InputError) as ei:
        settings(base, **changes)
    assert str(ei.value) == message


def test_an_unknown_step_names_the_choices(base):
    with pytest.raises(InputError) as ei:
        settings(base, step="fly")
    assert str(ei.value).startswith("config: step: unknown or unsupported step 'fly' (choose: verify_state, ")
    assert "verify (verify_state)" in str(ei.value)


# -------------------------------------------------------------------------------------------- optimizer
def test_a_reflection_model_must_be_a_known_lm_config(base):
    with pytest.raises(InputError) as ei:
        settings(base, reflection_lm="gpt-9")
    assert str(ei.value).startswith("reflection_lm: no lm config 'gpt-9' (one of embedded, ")
    assert settings(base, reflection_lm="vllm").reflection_lm == "vllm"


def test_gepa_needs_a_reflection_model_and_its_package(base, monkeypatch):
    with pytest.raises(InputError) as ei:
        settings(base, optimizer="gepa")
    assert str(ei.value).startswith("optimizer=gepa needs a reflection model: reflection_lm=<conf/lm name> (one of ")
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "gepa" else real(name, *a))
    with pytest.raises(InputError) as ei:
        settings(base, optimizer="gepa", reflection_lm="vllm")
    assert str(ei.value) == "optimizer=gepa needs the gepa package: .venv/bin/pip install gepa"


def test_mipro_needs_optuna(base, monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "optuna" else real(name, *a))
    with pytest.raises(InputError) as ei:
        settings(base, optimizer="mipro")
    assert str(ei.value) == "optimizer=mipro needs optuna: .venv/bin/pip install 'dspy[optuna]'"
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: object() if name == "optuna" else real(name, *a))
    check_optimizer(settings(base, optimizer="bootstrap").model_copy(update={"optimizer": "mipro"}))  # no error


# -------------------------------------------------------------------------------------------- problems
def test_problems_are_drawn_outside_the_excluded_set(base):
    s = settings(base, count=3, seed=0, exclude_seed=0, exclude_count=2)
    problems, left_out = draw_problems(DOMAIN, s)
    later = generate(DOMAIN, 3, 5, 0)[2:]  # the seed's first two are ip-run's: the next three instead
    assert [problem_key(p) for p in problems] == [problem_key(p) for p in later] and left_out == 2
    assert [p.problem_id for p in problems] == ["p03", "p04", "p05"]


def test_without_an_excluded_set_the_seeds_first_problems_are_drawn(base):
    for changes in ({"exclude_seed": None}, {"exclude_count": 0}):
        problems, left_out = draw_problems(DOMAIN, settings(base, count=3, seed=2, **changes))
        assert [problem_key(p) for p in problems] == [problem_key(p) for p in generate(DOMAIN, 3, 3, 2)]
        assert left_out == 0


def test_the_shipped_draw_leaves_out_ip_runs_problems(base):
    s = settings(base)
    problems, left_out = draw_problems(DOMAIN, s)
    excluded = {problem_key(p) for p in generate(DOMAIN, 3, 20, 0)}
    assert len(problems) == 8 and not {problem_key(p) for p in problems} & excluded and left_out == 4
    assert len({problem_key(p) for p in problems}) == 8


def test_more_problems_than_the_domain_has_is_an_input_error_naming_count(base):
    with pytest.raises(InputError) as ei:
        draw_problems(DOMAIN, settings(base, n=2, count=5, exclude_seed=None))
    assert str(ei.value) == ("count: only 4 distinct non-trivial problems found for blocksworld n=2 after 10000 draws, "
                             "asked for 5")


def test_a_problems_key_is_its_init_and_goal():
    p = generate(DOMAIN, 3, 1, 0)[0]
    assert problem_key(p) == (frozenset(p.init), frozenset(p.goal_pos), frozenset(p.goal_neg))


@pytest.mark.parametrize("count, fraction, sizes", [
    (8, 0.5, (4, 4)), (3, 0.5, (1, 2)), (2, 0.01, (1, 1)), (5, 0.99, (1, 4)), (10, 0.25, (7, 3)),
])
def test_the_split_keeps_at_least_one_problem_on_each_side_dev_last(count, fraction, sizes):
    problems = [f"p{k}" for k in range(count)]
    train, dev = split_problems(problems, fraction)
    assert (len(train), len(dev)) == sizes and train + dev == problems


# -------------------------------------------------------------------------------------------- reflection
def test_the_reflection_model_comes_from_the_factory_the_config_or_nowhere(base, tmp_path):
    writer = TranscriptWriter(tmp_path / "t.jsonl")
    made = scripted_lm(lambda s, x: {}, writer, name="reflect")[0]
    assert reflection_lm(settings(base), writer, lambda w: made if w is writer else None) is made
    assert reflection_lm(settings(base), writer, None) is None
    lm = reflection_lm(settings(base, reflection_lm="vllm"), writer, None)
    assert (lm.lm_name, lm.model) == ("vllm", "hosted_vllm/Qwen2.5-7B-Instruct")
