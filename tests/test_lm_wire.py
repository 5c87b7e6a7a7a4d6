"""What each conf/lm/*.yaml puts on the wire, checked against the provider's documentation.

A loopback recorder (tests/support/loopback.py) speaks OpenAI's chat completions, Ollama's /api/chat and
Gemini's generateContent; each test builds the configured LM, makes one typed call through the project's
adapter and reads the request body the server received: where the output schema is (in the provider's
documented form), which keywords were left out, and the names of the token cap, temperature and seed.
Also here: retries and timeouts (a timed-out request is not re-sent to a server still computing it), the
counting of every request sent, and the repair turn.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any, Literal

import dspy
import pytest
from dspy.utils.exceptions import AdapterParseError, LMServerError, LMTimeoutError
from netutil import NO_LOOPBACK, loopback_ok

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from ip_runtime.lm import (  # noqa: E402
    LMConfigError,
    TranscriptWriter,
    TypedJSONAdapter,
    UsageMeter,
    available,
    build_lm,
    read_transcript,
)
from ip_runtime.lm.structured import plan_for, provider_schema, resolve_mode  # noqa: E402
from signatures.vocab import bounded_list_type, pattern_type  # noqa: E402
from support.loopback import LoopbackLLM  # noqa: E402

pytestmark = pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)

ACTION = r"^\((pickup|stack)( (b1|b2)){0,2}\)$"
Action = pattern_type("Action", ACTION)
Blocks = bounded_list_type("Blocks", Literal["b1", "b2"], 2)


class NextAction(dspy.Signature):
    """Name the next action and the blocks it moves."""

    state: str = dspy.InputField()
    action: Action = dspy.OutputField()
    blocks: Blocks = dspy.OutputField()
    holds: bool = dspy.OutputField()


CAP, TEMPERATURE = 77, 0.3


@pytest.fixture
def recorder():
    with LoopbackLLM(delay_s=0.0, lifetime_s=120) as srv:
        yield srv


@pytest.fixture(autouse=True)
def keys(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-dummy-0000")
    monkeypatch.setenv("GEMINI_API_KEY", "gm-test-dummy-0000")
    for name in ("OPENAI_API_BASE", "OPENAI_BASE_URL", "GEMINI_API_BASE"):
        monkeypatch.delenv(name, raising=False)


def call(name: str, srv: LoopbackLLM, tmp_path: Path, **overrides: Any) -> tuple[str, dict, dict, Exception | None]:
    """(path, body the server received, transcript line, parse error or None) of one typed call."""
    path = tmp_path / f"{name}.jsonl"
    lm = build_lm(name, transcript=TranscriptWriter(path), cache=False, num_retries=0, **overrides)
    error = None
    with dspy.context(lm=lm, adapter=TypedJSONAdapter()):
        try:
            dspy.Predict(NextAction)(state="b1 on b2", config={"temperature": TEMPERATURE, "max_tokens": CAP})
        except AdapterParseError as exc:  # the recorder's answer broke a keyword the provider was not sent
            error = exc
    (route, body), = srv.requests_seen
    (line,) = read_transcript(path)
    return route, body, line, error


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


# --- OpenAI ------------------------------------------------------------------------------------------
# https://platform.openai.com/docs/guides/structured-outputs: response_format
#   {"type": "json_schema", "json_schema": {"name", "schema", "strict": true}}; strict mode takes a subset of
#   JSON Schema (every property required, additionalProperties false; "Supported schemas").
# https://platform.openai.com/docs/api-reference/chat/create: max_completion_tokens ("max_tokens ... is now
#   deprecated in favor of max_completion_tokens, and is not compatible with o-series models"), temperature, seed.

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


# --- vLLM and llama.cpp's servers ----------------------------------------------------------------------
# https://docs.vllm.ai/en/latest/features/structured_outputs/: response_format {"type": "json_schema",
#   "json_schema": {"name", "schema"}}; guided_json was an extra parameter until v0.12.0, which removed it.
# https://docs.vllm.ai/en/latest/serving/openai_compatible_server.html: sampling parameters max_tokens,
#   temperature, seed.
# ggml-org/llama.cpp tools/server/README.md: "The response_format parameter supports both plain JSON output
#   (e.g. {"type": "json_object"}) and schema-constrained JSON (e.g. {"type": "json_object", "schema": {...}}
#   or {"type": "json_schema", "json_schema": {"schema": ...}})"; grammar-based sampling enforces `pattern`.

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


# --- Ollama --------------------------------------------------------------------------------------------
# ollama/ollama docs/api.md, "Generate a chat completion" (POST /api/chat): "format: the format to return a
#   response in. Format can be json or a JSON schema"; "options: additional model parameters ... such as
#   temperature"; the Modelfile parameters num_predict (token cap) and seed.

def test_ollama_gets_the_schema_as_format_and_options(recorder, tmp_path):
    route, body, line, error = call("ollama", recorder, tmp_path, api_base=recorder.root)
    assert error is None and route == "/api/chat" and body["model"] == "llama3.1" and body["stream"] is False
    assert action_of(body["format"])["pattern"] == ACTION
    assert body["options"]["num_predict"] == CAP and body["options"]["temperature"] == TEMPERATURE
    assert body["options"]["seed"] == 0 and "response_format" not in body
    assert line["structured"]["mode"] == "ollama_format"


# --- Gemini --------------------------------------------------------------------------------------------
# https://ai.google.dev/api/generate-content#generationconfig: responseMimeType "application/json" with
#   responseJsonSchema (JSON Schema) or responseSchema (an OpenAPI subset, no regex patterns);
#   maxOutputTokens, temperature, seed. The REST API takes proto field names in either spelling
#   (camelCase or snake_case, as litellm sends them).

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


# --- a served reasoning model ------------------------------------------------------------------------
# https://docs.vllm.ai/en/latest/features/reasoning_outputs.html: `vllm serve ... --reasoning-parser
#   deepseek_r1` answers with message.reasoning_content beside message.content; structured outputs constrain
#   the content only. The request is an ordinary chat completion (max_tokens, temperature, seed).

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


# --- every config is covered -------------------------------------------------------------------------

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


# --- retries, timeouts and counting --------------------------------------------------------------------

def _probe(lm) -> Any:
    with dspy.context(lm=lm, adapter=TypedJSONAdapter()), UsageMeter() as usage:
        try:
            dspy.Predict(NextAction)(state="b1 on b2")
            error = None
        except Exception as exc:  # noqa: BLE001 - the test inspects it
            error = exc
    return usage.as_dict(), error


def test_a_timed_out_request_is_not_sent_again_while_the_server_computes_it(tmp_path):
    with LoopbackLLM(delay_s=0.0, faults=["hang"], hang_s=3.0, lifetime_s=600) as srv:
        path = tmp_path / "t.jsonl"
        lm = build_lm("vllm", transcript=TranscriptWriter(path), api_base=srv.api_base, cache=False,
                      timeout_s=1, num_retries=3, retry_timeouts=False)
        usage, error = _probe(lm)
        time.sleep(2.5)  # the server is still "computing" the abandoned request: nothing else may arrive
        assert isinstance(error, LMTimeoutError) and srv.requests == 1 and srv.max_concurrent == 1
    assert (usage["lm_calls"], usage["lm_requests"], usage["lm_failed_requests"], usage["lm_errors"]) == (1, 1, 1, 1)
    (line,) = read_transcript(path)
    assert line["error"]["type"] == "LMTimeoutError" and line["retried"] is False


def test_retry_timeouts_re_sends_and_every_request_is_counted(tmp_path):
    # the first request is held until the end, so the client times out on it however slow the machine; the
    # re-sent one is answered at once, with 3 s to arrive on a busy machine (was: a 3 s hang, a 1 s timeout)
    seen: list[dict] = []

    def the_first(body: dict) -> bool:
        seen.append(body)
        return len(seen) == 1

    with LoopbackLLM(delay_s=0.0, hold=the_first, lifetime_s=120) as srv:
        lm = build_lm("vllm", api_base=srv.api_base, cache=False, timeout_s=3, num_retries=1, retry_timeouts=True)
        usage, error = _probe(lm)
        assert error is None and srv.requests == 2 and srv.holding.is_set()
    assert (usage["lm_calls"], usage["lm_requests"], usage["lm_failed_requests"], usage["lm_errors"]) == (1, 2, 1, 0)


def test_server_errors_are_retried_one_transcript_line_per_request(tmp_path):
    with LoopbackLLM(delay_s=0.0, faults=["500", "500"], lifetime_s=600) as srv:
        path = tmp_path / "t.jsonl"
        lm = build_lm("vllm", transcript=TranscriptWriter(path), api_base=srv.api_base, cache=False, num_retries=2)
        usage, error = _probe(lm)
        assert error is None and srv.requests == 3
    lines = read_transcript(path)
    assert [line["attempt"] for line in lines] == [1, 2, 3] and len({line["request_key"] for line in lines}) == 1
    assert [line.get("retried") for line in lines] == [True, True, None] and lines[-1]["response"]
    assert (usage["lm_calls"], usage["lm_requests"], usage["lm_failed_requests"]) == (1, 3, 2)


def test_when_every_request_fails_the_calls_and_requests_are_still_counted(tmp_path):
    with LoopbackLLM(delay_s=0.0, faults=["500"] * 10, lifetime_s=600) as srv:
        lm = build_lm("vllm", api_base=srv.api_base, cache=False, num_retries=3)
        usage, error = _probe(lm)
        sent = srv.requests
    assert isinstance(error, LMServerError) and sent == 4
    assert (usage["lm_calls"], usage["lm_requests"], usage["lm_failed_requests"], usage["lm_errors"]) == (1, 4, 4, 1)


# --- repair ---------------------------------------------------------------------------------------------

def test_repair_re_asks_once_quoting_the_parse_error(tmp_path):
    with LoopbackLLM(delay_s=0.0, faults=["garbage"], lifetime_s=600) as srv:
        path = tmp_path / "t.jsonl"
        lm = build_lm("vllm", transcript=TranscriptWriter(path), api_base=srv.api_base, cache=False, repair=1)
        usage, error = _probe(lm)
        assert error is None and srv.requests == 2
        (_, again) = srv.requests_seen[1]
    assert (usage["lm_calls"], usage["lm_repairs"], usage["lm_requests"]) == (2, 1, 2)
    assert again["messages"][-2] == {"role": "assistant", "content": "no JSON here, sorry"}
    assert "could not be read" in again["messages"][-1]["content"] and "JSON" in again["messages"][-1]["content"]
    assert "response_format" in again  # the re-ask is constrained like the first
    first, second = read_transcript(path)
    assert "repair" not in first["tags"] and second["tags"]["repair"] == 1


def test_without_repair_an_unreadable_answer_fails_the_step(tmp_path):
    with LoopbackLLM(delay_s=0.0, faults=["garbage"], lifetime_s=600) as srv:
        lm = build_lm("vllm", api_base=srv.api_base, cache=False)
        usage, error = _probe(lm)
        assert srv.requests == 1
    assert isinstance(error, AdapterParseError) and usage["lm_calls"] == 1 and usage["lm_repairs"] == 0


def test_transcripts_say_what_was_sent(recorder, tmp_path):
    route, body, line, error = call("vllm", recorder, tmp_path, api_base=recorder.api_base,
                                    structured="json_object_schema")
    # config: what the caller asked (the replay key); sent: the provider's form of it
    assert line["config"]["response_format"]["type"] == "json_schema"
    assert line["sent"]["response_format"] == json.loads(json.dumps(body["response_format"]))


def test_an_episode_whose_requests_all_fail_records_every_request(tmp_path, composed):
    """Issue 10, item 7: a record said lm_calls=0 although requests had been sent."""
    from ip_runtime.records.episode import read_jsonl
    from ip_runtime.run.job import run

    with LoopbackLLM(delay_s=0.0, faults=["500"] * 100, lifetime_s=120) as srv:
        cfg = composed(["lm=vllm", f"lm.api_base={srv.api_base}", "lm.num_retries=1", "count=1", "cache=false",
                       "progress=false", f"run_dir={tmp_path}"])
        run(cfg)
        sent = srv.requests
    (record,) = read_jsonl(tmp_path / "episodes.jsonl")
    assert record["error"] and "LMServerError" in record["error"]
    assert sent >= 2 and record["lm_requests"] == record["lm_failed_requests"] == sent
    assert record["lm_calls"] == sent // 2 >= 1  # each call: the first request and its one retry
