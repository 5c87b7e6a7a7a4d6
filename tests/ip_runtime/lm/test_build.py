"""`ip_runtime.lm.build`: `build_lm` and the conf/lm settings. Every config loads and the served ones build without
keys, a Hydra node builds, bad settings are refused by name; a hosted model whose API key variable is not set fails fast
naming it, before a run writes anything; ``lm.reasoning_effort`` is sent only when set (an OpenAI reasoning model
getting its cap as ``max_completion_tokens``) and is refused where no provider takes it."""

from __future__ import annotations

import os

import dspy
import pytest
from support.lm_wire import upstream  # noqa: F401, F811  (a fixture)

from ip_runtime.lm import (
    LlamaCppEngine,
    LMConfigError,
    available,
    build_lm,
    load_settings,
)

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.configs import composed
from support.lm_wire import Step, ask

from ip_runtime.core.errors import InputError
from ip_runtime.lm import (  # noqa: E402
    TypedJSONAdapter,
)
from ip_runtime.run.job import run


@pytest.mark.parametrize("name, variable", [("openai", "OPENAI_API_KEY"), ("gemini", "GEMINI_API_KEY")])
def test_hosted_config_without_key_fails_fast_naming_the_variable(name, variable, monkeypatch):
    monkeypatch.delenv(variable, raising=False)
    with pytest.raises(LMConfigError, match=variable):
        build_lm(name)
    monkeypatch.setenv(variable, "test-key-not-real")
    lm = build_lm(name)
    assert lm.model == load_settings(name).model and lm.retries == 5 and lm.num_retries == 0  # ours, not DSPy's

def test_every_config_loads_and_served_ones_build_without_keys(monkeypatch):
    assert {"embedded", "openai", "gemini", "ollama", "vllm", "replay"} <= set(available())
    for name in available():
        settings = load_settings(name)
        assert settings.name == name
    monkeypatch.delenv("VLLM_API_KEY", raising=False)
    vllm = build_lm("vllm", api_base="http://127.0.0.1:9/v1", model="hosted_vllm/some-model")
    assert vllm.kwargs["api_base"] == "http://127.0.0.1:9/v1" and vllm.kwargs["timeout"] == load_settings("vllm").timeout_s
    assert build_lm("ollama").model.startswith("ollama_chat/")
    with pytest.raises(LMConfigError, match="lm.path"):
        build_lm("replay")
    with pytest.raises(LMConfigError, match="temperatur"):
        build_lm({**load_settings("embedded").model_dump(), "temperatur": 1})
    with pytest.raises(LMConfigError, match="choose one of"):
        build_lm("no-such-model")

def test_build_lm_takes_a_hydra_node():
    from omegaconf import OmegaConf

    node = OmegaConf.create({"lm": load_settings("embedded").model_dump()}).lm
    lm = build_lm(node)
    assert lm.model == "local/smollm2" and isinstance(lm.engine, LlamaCppEngine)


def test_reasoning_effort_reaches_the_server_and_is_not_sent_by_default(upstream, tmp_path):
    ask(upstream.api_base, tmp_path / "default.jsonl")
    ask(upstream.api_base, tmp_path / "high.jsonl", reasoning_effort="high")
    (_, default), (_, high) = upstream.requests_seen
    assert "reasoning_effort" not in default and high["reasoning_effort"] == "high"

def test_an_openai_reasoning_model_gets_its_effort_and_its_cap_once(upstream, tmp_path, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-dummy-0000")
    monkeypatch.setenv("OPENAI_API_BASE", upstream.api_base)
    with pytest.raises(LMConfigError, match="temperature=1.0 or None and max_tokens >= 16000"):
        build_lm("openai", model="openai/o4-mini")  # dspy.LM's own rule, as a one-line config error
    lm = build_lm("openai", model="openai/o4-mini", temperature=1.0, max_tokens=16000, reasoning_effort="low",
                  cache=False, num_retries=0)
    with dspy.context(lm=lm, adapter=TypedJSONAdapter()):
        dspy.Predict(Step)(state="b1 on b2", config={"temperature": 1.0})
    (_, body), = upstream.requests_seen
    assert body["model"] == "o4-mini" and body["reasoning_effort"] == "low"
    assert body["max_completion_tokens"] == 16000 and "max_tokens" not in body

def test_reasoning_effort_is_refused_where_no_provider_takes_it():
    with pytest.raises(LMConfigError, match="lm.reasoning_effort=high .* takes none"):
        build_lm("embedded", reasoning_effort="high")
    with pytest.raises(LMConfigError, match="reasoning_effort"):
        build_lm("vllm", reasoning_effort="extreme")


def test_a_missing_key_fails_before_anything_is_written(tmp_path, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    with pytest.raises(InputError, match="OPENAI_API_KEY"):
        run(composed(["lm=openai", f"run_dir={tmp_path}"]))
    assert list(tmp_path.iterdir()) == []
