"""`ip_runtime.lm.thinking`: thinking told apart from the answer (think tags, also a block opened in the prompt or cut
off at the cap; reasoning_content; thinking blocks as dicts or litellm objects), reasoning token counts where servers
report them, and a whole scripted episode with thinking recorded as without it, its thinking and tokens kept."""

from __future__ import annotations

import os

import pytest
from support.reasoning_proxy import REASONING_TOKENS, thought_for
from support.thinking import episode_with

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.lm.thinking import reasoning_tokens, separate, split_think_tags  # noqa: E402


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
