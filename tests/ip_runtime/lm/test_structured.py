"""`ip_runtime.lm.structured`: what each conf/lm config puts on the wire, recorded by a loopback server and checked
against the provider's documentation: the output schema in the provider's form (OpenAI's strict json_schema,
llama-cpp-python's json_object, vLLM's json_schema or guided_json, Ollama's format, Gemini's response schema), the
keywords dropped yet still checked on the client, the token cap, temperature, seed and reasoning-effort names; the
structured-output mode chosen per provider, the modes a backend cannot send refused, a wire check for each config."""

from __future__ import annotations

import os
from typing import Any

import pytest
from support.lm_wire import recorder  # noqa: F401, F811  (a fixture)
from support.netutil import NO_LOOPBACK, loopback_ok

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.lm_wire import ACTION, CAP, TEMPERATURE, call
from support.loopback import LoopbackLLM  # noqa: E402

from ip_runtime.lm import (  # noqa: E402
    LMConfigError,
    available,
    build_lm,
)
from ip_runtime.lm.structured import plan_for, provider_schema, resolve_mode  # noqa: E402

pytestmark = [
    pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK),
]


@pytest.fixture(autouse=True)
def keys(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-dummy-0000")
    monkeypatch.setenv("GEMINI_API_KEY", "gm-test-dummy-0000")
    for name in ("OPENAI_API_BASE", "OPENAI_BASE_URL", "GEMINI_API_BASE"):
        monkeypatch.delenv(name, raising=False)

def keywords(schema: Any) -> set[str]:
    if isinstance(schema, list):
        return set().union(*map(keywords, schema)) if schema else set()
    if not isinstance(schema, dict):
        return set()
    found = set(schema)
    for key, value in schema.items():
        if key in ("properties", "$defs"):
            found |= set().union(*map(keywords, value.values())) if value else set()
        elif isinstance(value, (dict, list)):
            found |= keywords(value)
    return found

def action_of(schema: dict) -> dict:
    return schema["properties"]["action"]

def test_openai_gets_strict_json_schema_without_patterns_and_max_completion_tokens(recorder, tmp_path, monkeypatch):
    monkeypatch.setenv("OPENAI_API_BASE", recorder.api_base)  # lm.api_base stays null: OpenAI's own endpoint
    route, body, line, error = call("openai", recorder, tmp_path)
    assert route == "/v1/chat/completions" and body["model"] == "gpt-4o-mini"
    fmt = body["response_format"]
    assert fmt["type"] == "json_schema" and fmt["json_schema"]["strict"] is True and fmt["json_schema"]["name"]
    schema = fmt["json_schema"]["schema"]
    assert schema["additionalProperties"] is False and set(schema["required"]) == {"action", "blocks", "holds"}
    assert not {"pattern", "maxItems", "minItems", "maxLength"} & keywords(schema)
    assert schema["properties"]["blocks"]["items"]["enum"] == ["b1", "b2"]  # what strict mode does enforce
    assert body["max_completion_tokens"] == CAP and "max_tokens" not in body
    assert body["temperature"] == TEMPERATURE and body["seed"] == 0
    assert line["structured"] == {"mode": "json_schema", "form": "response_format.json_schema",
                                  "dropped": ["maxItems", "pattern"]}
    # the pattern was not sent, but it is still checked: the recorder's "(done)" is refused on the client
    assert error is not None and "pattern" in str(error)

def test_openai_config_pointed_at_a_compatible_server_sends_its_form_and_max_tokens(recorder, tmp_path):
    # llama-cpp-python's server (docs: README "JSON Schema Mode"; llama_cpp/server/types.py,
    # CreateChatCompletionRequest: max_tokens, temperature, seed, response_format {"type": "json_object", "schema"};
    # it has no max_completion_tokens and drops unknown fields).
    route, body, line, error = call("openai", recorder, tmp_path, api_base=recorder.api_base,
                                    structured="json_object_schema")
    assert error is None
    assert body["response_format"]["type"] == "json_object"
    assert action_of(body["response_format"]["schema"])["pattern"] == ACTION  # a grammar server enforces it all
    assert body["max_tokens"] == CAP and "max_completion_tokens" not in body
    assert body["temperature"] == TEMPERATURE and body["seed"] == 0
    assert line["structured"]["form"] == "response_format.json_object+schema"

def test_vllm_default_sends_the_full_schema_as_json_schema(recorder, tmp_path):
    route, body, line, error = call("vllm", recorder, tmp_path, api_base=recorder.api_base)
    assert error is None and route == "/v1/chat/completions"
    fmt = body["response_format"]
    assert fmt["type"] == "json_schema" and "strict" not in fmt["json_schema"]
    schema = fmt["json_schema"]["schema"]
    assert action_of(schema)["pattern"] == ACTION and schema["properties"]["blocks"]["maxItems"] == 2
    assert body["max_tokens"] == CAP and body["temperature"] == TEMPERATURE and body["seed"] == 0
    assert "guided_json" not in body and line["structured"]["mode"] == "json_schema"

def test_vllm_guided_json_sends_the_schema_as_the_extra_parameter(recorder, tmp_path):
    route, body, line, error = call("vllm", recorder, tmp_path, api_base=recorder.api_base, structured="guided_json")
    assert error is None and "response_format" not in body
    assert action_of(body["guided_json"])["pattern"] == ACTION
    assert body["max_tokens"] == CAP and line["structured"]["form"] == "extra_body.guided_json"

def test_prompt_only_sends_no_schema(recorder, tmp_path):
    route, body, line, error = call("vllm", recorder, tmp_path, api_base=recorder.api_base, structured="prompt_only")
    assert not {"response_format", "guided_json", "format", "structured_outputs"} & set(body)
    system = body["messages"][0]["content"]
    assert "must adhere to the JSON schema" in system and "pattern" in system  # the schema is in the prompt only
    assert line["structured"] == {"mode": "prompt_only", "form": "prompt"} and "response_format" not in line["config"]

def test_free_strings_and_arrays_get_a_cap_for_grammar_servers():
    schema = {"type": "object", "properties": {"reason": {"type": "string"}, "atoms": {"type": "array",
                                                                                         "items": {"type": "string"}}}}
    full, dropped = provider_schema(schema, "full", 400, 32)
    assert full["properties"]["reason"]["maxLength"] == 400 and full["properties"]["atoms"]["maxItems"] == 32
    strict, dropped = provider_schema(full, "openai_strict")
    assert "maxLength" not in strict["properties"]["reason"] and dropped == ["maxItems", "maxLength"]

def test_ollama_gets_the_schema_as_format_and_options(recorder, tmp_path):
    route, body, line, error = call("ollama", recorder, tmp_path, api_base=recorder.root)
    assert error is None and route == "/api/chat" and body["model"] == "llama3.1" and body["stream"] is False
    assert action_of(body["format"])["pattern"] == ACTION
    assert body["options"]["num_predict"] == CAP and body["options"]["temperature"] == TEMPERATURE
    assert body["options"]["seed"] == 0 and "response_format" not in body
    assert line["structured"]["mode"] == "ollama_format"

def _gen(config: dict, name: str) -> Any:
    snake = "".join(f"_{c.lower()}" if c.isupper() else c for c in name)
    return config.get(name, config.get(snake))

def test_gemini_gets_a_response_json_schema_without_patterns(recorder, tmp_path):
    route, body, line, error = call("gemini", recorder, tmp_path, api_base=f"{recorder.root}/v1beta")
    assert route == "/v1beta/models/gemini-2.5-flash-lite:generateContent"
    config = body["generationConfig"]
    assert _gen(config, "responseMimeType") == "application/json"
    schema = _gen(config, "responseJsonSchema") or _gen(config, "responseSchema")
    assert schema is not None and "pattern" not in keywords(schema)
    assert schema["properties"]["blocks"]["items"]["enum"] == ["b1", "b2"]
    assert _gen(config, "maxOutputTokens") == CAP and config["temperature"] == TEMPERATURE and config["seed"] == 0
    assert line["structured"]["dropped"] == ["pattern"]
    assert error is not None and "pattern" in str(error)  # the answer is checked against the full type here

def test_vllm_reasoning_sends_the_schema_a_large_cap_and_its_effort_only_when_set(recorder, tmp_path):
    route, body, line, error = call("vllm_reasoning", recorder, tmp_path, api_base=recorder.api_base)
    assert error is None and route == "/v1/chat/completions"
    assert body["model"] == "deepseek-ai/DeepSeek-R1-Distill-Qwen-7B" and body["response_format"]["type"] == "json_schema"
    assert "reasoning_effort" not in body and "reasoning_effort" not in line["lm_defaults"]
    assert build_lm("vllm_reasoning").kwargs["max_tokens"] == 8192  # thinking counts against the cap
    with LoopbackLLM(delay_s=0.0, lifetime_s=120) as other:
        _, body, line, _ = call("vllm_reasoning", other, tmp_path / "effort", api_base=other.api_base,
                                reasoning_effort="low")
    assert body["reasoning_effort"] == "low" and line["lm_defaults"]["reasoning_effort"] == "low"

WIRE_CHECKS = {
    "openai": "test_openai_gets_strict_json_schema_without_patterns_and_max_completion_tokens",
    "vllm": "test_vllm_default_sends_the_full_schema_as_json_schema",
    "vllm_reasoning": "test_vllm_reasoning_sends_the_schema_a_large_cap_and_its_effort_only_when_set",
    "ollama": "test_ollama_gets_the_schema_as_format_and_options",
    "gemini": "test_gemini_gets_a_response_json_schema_without_patterns",
    # in-process: no wire; the embedded engine's grammar is checked in test_lm.py
    # (test_engine_turns_a_json_schema_into_a_grammar), replay answers without sending anything
    "embedded": "test_in_process_configs_hand_dspy_s_schema_through",
    "replay": "test_in_process_configs_hand_dspy_s_schema_through",
    "synthetic": "test_in_process_configs_hand_dspy_s_schema_through",  # tests/test_synthetic.py: its answers
}

def test_every_lm_config_has_a_wire_check():
    assert set(available()) == set(WIRE_CHECKS), "add a request-shape test for the new conf/lm file"
    assert all(callable(globals()[name]) for name in WIRE_CHECKS.values())

def test_in_process_configs_hand_dspy_s_schema_through():
    for name in ("embedded", "replay", "synthetic"):
        plan = plan_for(name and "auto", "local/smollm2", name)
        assert plan.passthrough and plan.mode == "json_schema"
        fmt = {"type": "json_schema", "json_schema": {"name": "X", "schema": {"type": "object"}}}
        sent, structured = plan.apply({"response_format": fmt, "temperature": 0})
        assert sent["response_format"] is fmt
    stripped, structured = plan_for("prompt_only", "local/smollm2", "embedded").apply({"response_format": fmt})
    assert "response_format" not in stripped and structured.mode == "prompt_only"

@pytest.mark.parametrize("model, mode", [("openai/gpt-4o-mini", "json_schema"), ("gemini/x", "json_schema"),
                                         ("hosted_vllm/x", "json_schema"), ("ollama_chat/x", "ollama_format"),
                                         ("ollama/x", "ollama_format"), ("anthropic/x", "json_schema")])
def test_auto_chooses_by_provider(model, mode):
    assert resolve_mode("auto", model) == mode

def test_modes_a_backend_cannot_send_are_config_errors():
    with pytest.raises(LMConfigError, match="ollama_format needs an Ollama model"):
        build_lm("vllm", structured="ollama_format")
    with pytest.raises(LMConfigError, match="json_schema .* or prompt_only"):
        build_lm("embedded", structured="guided_json")
    with pytest.raises(LMConfigError, match="structured"):
        build_lm("vllm", structured="xml")
