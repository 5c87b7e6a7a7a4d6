"""Reasoning models: thinking told apart from the answer, kept, shown and counted; `lm.reasoning_effort`.

The splitting is tested on canned text and, end to end, on a canned loopback server (`LoopbackLLM`) behind
`ReasoningProxy`, which rewrites its answers the way reasoning servers send them (``<think>`` in the
content; ``reasoning_content`` with ``usage.completion_tokens_details.reasoning_tokens``). The proxy's
thinking carries a decoy JSON answer, so thinking parsed as the answer would give other fields.
The real llama-cpp-python server behind the same proxy is in tests/test_reasoning_served.py.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import dspy
import pytest
from dspy.lm15 import Message, Response, ThinkingPart, Usage
from netutil import NO_LOOPBACK, loopback_ok
from support.loopback import LoopbackLLM
from support.scripted import ScriptedEngine

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from reasoning_proxy import REASONING_TOKENS, ReasoningProxy, thought_for  # noqa: E402

from ip_runtime.lm import (  # noqa: E402
    LMConfigError,
    TranscriptWriter,
    TypedJSONAdapter,
    UsageMeter,
    build_lm,
    read_transcript,
)
from ip_runtime.lm.thinking import reasoning_tokens, separate, split_think_tags  # noqa: E402

# ------------------------------------------------------------------------------------------ splitting


@pytest.mark.parametrize("text, answer, thinking", [
    ('<think>\nA, then B.\n</think>\n\n{"a": 1}', '{"a": 1}', "A, then B."),
    ('<think>one</think><think>two</think>{"a": 1}', '{"a": 1}', "one\n\ntwo"),
    ('  <THINKING>x</THINKING> {"a": 1}', '{"a": 1}', "x"),
    ("R1's template opened the block in the prompt.\n</think>\n\n{\"a\": 1}", '{"a": 1}',
     "R1's template opened the block in the prompt."),
    ('<think>cut off at the cap, no answer', "", "cut off at the cap, no answer"),
    ('{"a": "a model quoting </think> in its answer"}', '{"a": "a model quoting </think> in its answer"}', None),
    ('{"a": "<think>inside</think>"}', '{"a": "<think>inside</think>"}', None),
    ('{"a": 1}', '{"a": 1}', None),
])
def test_think_tags_are_split_off_the_answer(text, answer, thinking):
    assert split_think_tags(text) == (answer, thinking)


def test_separate_takes_every_form_and_leaves_plain_answers_alone():
    plain, none = separate(['{"a": 1}'])
    assert plain == ['{"a": 1}'] and none == [None]
    tagged, (t,) = separate(['<think>why</think>{"a": 1}'])
    assert tagged == [{"text": '{"a": 1}', "reasoning_content": "why"}] and (t.text, t.source) == ("why", "think_tags")
    given, (g,) = separate([{"text": '{"a": 1}', "reasoning_content": "vLLM's parser"}])
    assert given == [{"text": '{"a": 1}', "reasoning_content": "vLLM's parser"}] and g.source == "reasoning_content"
    raw = {"choices": [{"message": {"content": '{"a": 1}', "thinking_blocks": [
        {"type": "thinking", "thinking": "block one"}, {"type": "thinking", "thinking": "block two"}]}}]}
    blocks, (b,) = separate(['{"a": 1}'], raw)
    assert blocks == ['{"a": 1}'] and (b.text, b.source) == ("block one\n\nblock two", "thinking_blocks")
    import litellm  # the raw response as DSPy's litellm engine holds it: objects, not dicts

    response = litellm.ModelResponse(choices=[{"index": 0, "finish_reason": "stop", "message": {
        "role": "assistant", "content": '{"a": 1}', "thinking_blocks": [{"type": "thinking", "thinking": "obj"}]}}])
    assert [t.text for t in separate(['{"a": 1}'], response)[1]] == ["obj"]


def test_reasoning_tokens_are_read_where_servers_report_them():
    assert reasoning_tokens({"completion_tokens": 50, "completion_tokens_details": {"reasoning_tokens": 30}}) == 30
    assert reasoning_tokens({"completion_tokens": 5, "reasoning_tokens": 3}) == 3
    assert reasoning_tokens({"completion_tokens": 5, "completion_tokens_details": None}) is None
    assert reasoning_tokens({}) is None and reasoning_tokens(None) is None


# ------------------------------------------------------------------------------ a canned served model


class Step(dspy.Signature):
    """Name the next action and whether it is feasible."""

    state: str = dspy.InputField()
    action: str = dspy.OutputField()
    feasible: bool = dspy.OutputField()


@pytest.fixture
def upstream():
    if not loopback_ok():
        pytest.skip(NO_LOOPBACK)
    with LoopbackLLM(delay_s=0.0, lifetime_s=120) as srv:
        yield srv


def ask(api_base: str, path: Path, **overrides) -> tuple[dspy.Prediction, dict, dict]:
    lm = build_lm("vllm", transcript=TranscriptWriter(path), api_base=api_base, model="hosted_vllm/canned",
                  cache=False, num_retries=0, **overrides)
    with dspy.context(lm=lm, adapter=TypedJSONAdapter()), UsageMeter() as usage:
        answer = dspy.Predict(Step)(state="b1 on b2")
    (line,) = read_transcript(path)
    return answer, line, usage.as_dict()


@pytest.mark.parametrize("form", ["think_tags", "open_in_prompt", "reasoning_content"])
def test_a_served_answer_with_thinking_parses_as_without_it(form, upstream, tmp_path):
    with ReasoningProxy(upstream.api_base) as proxy:
        plain, plain_line, plain_usage = ask(proxy.api_base, tmp_path / "plain.jsonl")
        proxy.form = form
        thought, line, usage = ask(proxy.api_base, tmp_path / f"{form}.jsonl")
    assert proxy.upstream_requests == 1  # the same request, the same upstream answer: only the form differs
    assert dict(thought) == dict(plain) and thought.action != "(decoy-action)"
    assert plain_line["reasoning"] is None and plain_line["reasoning_tokens"] is None
    assert line["reasoning"] == thought_for(1)
    # litellm moves a leading <think>...</think> into reasoning_content itself; the open-in-prompt form it leaves
    assert line["reasoning_source"] == {"think_tags": "reasoning_content", "open_in_prompt": "think_tags"}.get(form, form)
    assert line["response"] == plain_line["response"]  # the answer alone, as the adapter parsed it
    assert "<think>" not in line["response"] and "decoy" not in line["response"]
    if form == "reasoning_content":
        assert line["reasoning_tokens"] == usage["reasoning_tokens"] == REASONING_TOKENS
        assert usage["completion_tokens"] == plain_usage["completion_tokens"] + REASONING_TOKENS
    else:  # a server without a reasoning parser reports no reasoning tokens
        assert line["reasoning_tokens"] is None and usage["reasoning_tokens"] == 0


def test_a_recorded_thinking_replays_as_thinking(upstream, tmp_path):
    with ReasoningProxy(upstream.api_base, form="reasoning_content") as proxy:
        served, _, _ = ask(proxy.api_base, tmp_path / "served.jsonl")
    lm = build_lm("replay", path=str(tmp_path / "served.jsonl"), transcript=TranscriptWriter(tmp_path / "replay.jsonl"))
    with dspy.context(lm=lm, adapter=TypedJSONAdapter()), UsageMeter() as usage:
        replayed = dspy.Predict(Step)(state="b1 on b2")
    (line,) = read_transcript(tmp_path / "replay.jsonl")
    assert dict(replayed) == dict(served)
    assert line["reasoning"] == thought_for(1) and line["reasoning_tokens"] == usage.reasoning_tokens == REASONING_TOKENS


# ------------------------------------------------------------------------------------ reasoning effort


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


# ------------------------------------------------------------------------------------- the config hash


def test_the_new_key_leaves_every_old_hash_alone_and_counts_when_set():
    from support.configs import composed

    from ip_runtime.run.job import _config_hash_v1, config_hash, settings_from

    for lm in ("vllm", "openai", "gemini", "ollama", "embedded"):
        s = settings_from(composed([f"lm={lm}"]))
        without = s.model_copy(update={"lm": {k: v for k, v in s.lm.items() if k != "reasoning_effort"}})
        assert config_hash(s) == config_hash(without) and _config_hash_v1(s) == _config_hash_v1(without), lm
    base = settings_from(composed(["lm=vllm"]))
    high = settings_from(composed(["lm=vllm", "lm.reasoning_effort=high"]))
    low = settings_from(composed(["lm=vllm", "lm.reasoning_effort=low"]))
    assert len({config_hash(base), config_hash(high), config_hash(low)}) == 3


# ------------------------------------------------------------------------- whole episodes, scripted model


class ThinkingEngine(ScriptedEngine):
    """The scripted engine answering as a reasoning model: its thinking (with a decoy answer) in `<think>`
    tags before the answer, or as a thinking part with its token count (`reasoning_content` downstream)."""

    def __init__(self, answer, form: str) -> None:
        super().__init__(answer)
        self.form = form

    def complete(self, request):
        plain = super().complete(request)
        thought = thought_for(len(self.calls))
        if self.form == "think_tags":
            message = Message.assistant(f"<think>\n{thought}\n</think>\n\n{plain.message.parts[0].text}")
            usage = plain.usage
        else:
            message = Message(role="assistant", parts=(ThinkingPart(thought), plain.message.parts[0]))
            usage = Usage(input_tokens=plain.usage.input_tokens,
                          output_tokens=plain.usage.output_tokens + REASONING_TOKENS, reasoning_tokens=REASONING_TOKENS)
        return Response(id=None, model="scripted", message=message, finish_reason="stop", usage=usage)


def episode_with(form: str | None, run_dir: Path) -> tuple[dict, list[dict]]:
    from support.configs import composed
    from support.scripted import Oracle

    from ip_runtime.domains import load_domain
    from ip_runtime.lm import TranscribedLM
    from ip_runtime.planning.generators import generate
    from ip_runtime.records.episode import read_jsonl
    from ip_runtime.run.job import run

    dom = load_domain("blocksworld")
    oracle = Oracle(dom, {p.text: p.task(dom) for p in generate(dom, 3, 1, 0)})

    def factory(writer):
        eng = ThinkingEngine(oracle, form) if form else ScriptedEngine(oracle)
        return TranscribedLM("local/scripted", engine=eng, async_engine=eng.asynchronous(), transcript=writer,
                             lm_name="scripted", cache=False, num_retries=0)

    run(composed(["domain=blocksworld", "n=3", "count=1", "method=inverse_prompt", f"run_dir={run_dir}",
                  "progress=false"]), lm_factory=factory)
    (record,) = read_jsonl(run_dir / "episodes.jsonl")
    return record, read_transcript(run_dir / "transcripts.jsonl")


@pytest.mark.parametrize("form", ["think_tags", "reasoning_content"])
def test_a_whole_episode_with_thinking_records_as_without_it_and_shows_it(form, tmp_path):
    plain, plain_lines = episode_with(None, tmp_path / "plain")
    record, lines = episode_with(form, tmp_path / form)
    assert plain["success"] and plain["steps"]
    same = ("plan", "steps", "success", "validator_accepted", "attempts", "goal_check", "translation", "lm_calls",
            "prompt_tokens")
    assert {k: record[k] for k in same} == {k: plain[k] for k in same}
    assert [line["response"] for line in lines] == [line["response"] for line in plain_lines]
    assert [line["reasoning"] for line in lines] == [thought_for(k + 1) for k in range(len(lines))]
    assert record["reasoning_tokens"] == (REASONING_TOKENS * len(lines) if form == "reasoning_content" else 0)
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        return
    from ip_runtime.view import build_view

    page = build_view([tmp_path / form])
    proc = subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                           "--no-first-run", "--user-data-dir=" + str(tmp_path / ".chromium-profile"),
                           "--virtual-time-budget=4000", "--dump-dom", page.resolve().as_uri() + "#episode/0"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    # every step card says its calls carry thinking, and links to them
    cards = re.findall(r'<div class="step [^"]*" data-step="(\d+)".*?</div>', proc.stdout, re.S)
    links = re.findall(r'class="thinks"[^>]*>\s*· (\d+) with thinking<', proc.stdout)
    assert len(cards) == len(record["steps"]) and len(links) == len(record["steps"])
    assert all(int(n) >= 1 for n in links)
