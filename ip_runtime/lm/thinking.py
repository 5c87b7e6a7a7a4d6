"""A reasoning model's thinking, told apart from its answer wherever the server puts it.

Reasoning models (o3/o4-mini, Gemini thinking, DeepSeek-R1 and its distills, Qwen3 in thinking mode) send
their thinking in one of three places, and the answer a step parses must never include it:

- ``<think>…</think>`` before the answer in the message content (a server without a reasoning parser:
  llama.cpp, vLLM without ``--reasoning-parser``, Ollama's OpenAI route). R1's chat template opens the
  block in the prompt, so the content may start inside it and hold only the closing ``</think>``; a
  completion cut off by its token cap may hold an opening tag and no closing one (then there is no answer);
- ``reasoning_content`` on the message (vLLM's reasoning parsers, DeepSeek's API, and litellm's common
  field for every provider's thinking), which DSPy passes on as the output's ``reasoning_content``.
  litellm (1.113) itself moves a complete ``<think>…</think>`` at the very start of an OpenAI-compatible
  answer there, and newer vLLM's ``reasoning`` field too; the other tag forms, and every answer of the
  embedded engine (a reasoning GGUF run in-process), reach `split_think_tags` here;
- a provider's thinking parts (litellm's ``thinking_blocks``: Anthropic, Gemini through litellm).

`separate` rewrites DSPy's outputs so the adapter parses the answer alone (DSPy's adapters read an
output's ``text`` only) and returns the thinking for the transcript. The reasoning tokens a server reports
(``usage.completion_tokens_details.reasoning_tokens``, part of the completion tokens, as OpenAI counts them)
are read by `reasoning_tokens`; a server that puts ``<think>`` in the content reports none.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["Thinking", "split_think_tags", "separate", "reasoning_tokens", "thinking_blocks_of"]

# the tags reasoning models write (R1/Qwen3: think; some fine-tunes and litellm's parser: thinking, reasoning)
_TAGS = "think|thinking|reasoning"
_BLOCK = re.compile(rf"^\s*<({_TAGS})>(.*?)</\1>", re.S | re.I)
_CLOSE_ONLY = re.compile(rf"^(?!\s*<(?:{_TAGS})>)(.*?)</({_TAGS})>", re.S | re.I)
_OPEN_ONLY = re.compile(rf"^\s*<({_TAGS})>(.*)$", re.S | re.I)


@dataclass(frozen=True)
class Thinking:
    """The thinking of one output: its text and where the server put it."""

    text: str
    source: str  # think_tags | reasoning_content | thinking_blocks

    def as_dict(self) -> dict[str, str]:
        return {"text": self.text, "source": self.source}


def split_think_tags(text: str) -> tuple[str, str | None]:
    """(answer, thinking) of a content that may begin with thinking in tags; (text, None) when it does not.

    Only leading blocks count (several in a row are joined): a tag inside the answer, e.g. in a string a
    model quotes, is the answer's. An unclosed opening tag is all thinking (a completion cut off at its
    cap: the answer is empty, and the step fails to parse as it would without thinking)."""
    thoughts: list[str] = []
    rest = text
    while True:
        m = _BLOCK.match(rest)
        if m is None:
            break
        thoughts.append(m.group(2).strip())
        rest = rest[m.end():]
    if not thoughts:
        m = _CLOSE_ONLY.match(rest)
        if m is not None and m.group(1).lstrip()[:1] not in ("{", "["):  # not a JSON answer quoting the tag
            # the template opened the block in the prompt: everything before the closing tag is thinking
            thoughts.append(m.group(1).strip())
            rest = rest[m.end():]
        else:
            m = _OPEN_ONLY.match(rest)
            if m is not None:
                return "", m.group(2).strip()
    if not thoughts:
        return text, None
    return rest.lstrip(), "\n\n".join(t for t in thoughts if t)


def thinking_blocks_of(raw: Any) -> list[str]:
    """The text of litellm's `thinking_blocks` of each choice of a raw response ('' where it has none)."""
    from dspy.clients.legacy_outputs import value

    out = []
    try:
        choices = value(raw, "choices", None) or []
    except Exception:  # noqa: BLE001 - a raw response of another shape has no blocks
        return []
    for choice in choices:
        message = value(choice, "message", None)
        blocks = value(message, "thinking_blocks", None) if message is not None else None
        texts = []
        for block in blocks or []:
            text = value(block, "thinking", None) or value(block, "text", None)
            if isinstance(text, str) and text:
                texts.append(text)
        out.append("\n\n".join(texts))
    return out


def separate(outputs: list[Any], raw: Any = None) -> tuple[list[Any], list[Thinking | None]]:
    """DSPy's outputs with every answer free of thinking, and the thinking of each output (None: none).

    An output is DSPy's string or its dict (``text``, ``reasoning_content``, ...). An output whose answer
    held thinking in tags becomes a dict with the answer as ``text`` and the thinking as
    ``reasoning_content``; a provider's ``reasoning_content`` (or litellm's ``thinking_blocks`` in `raw`)
    is reported, the answer left as it is."""
    blocks = thinking_blocks_of(raw) if raw is not None else []
    new: list[Any] = []
    found: list[Thinking | None] = []
    for k, output in enumerate(outputs):
        text = output.get("text") if isinstance(output, Mapping) else output
        provided = output.get("reasoning_content") if isinstance(output, Mapping) else None
        thinking: Thinking | None = None
        if isinstance(provided, str) and provided.strip():
            thinking = Thinking(provided.strip(), "reasoning_content")
        elif k < len(blocks) and blocks[k]:
            thinking = Thinking(blocks[k].strip(), "thinking_blocks")
        if isinstance(text, str):
            answer, tagged = split_think_tags(text)
            if tagged is not None:
                thinking = (Thinking(tagged, "think_tags") if thinking is None
                            else Thinking(f"{thinking.text}\n\n{tagged}", thinking.source))
                base = dict(output) if isinstance(output, Mapping) else {}
                output = {**base, "text": answer, "reasoning_content": thinking.text}
            elif thinking is not None and text != text.lstrip():  # the blank lines that separated the thinking
                output = {**output, "text": text.lstrip()} if isinstance(output, Mapping) else text.lstrip()
        new.append(output)
        found.append(thinking)
    return new, found


def reasoning_tokens(usage: Mapping[str, Any] | None) -> int | None:
    """`usage.completion_tokens_details.reasoning_tokens` (also litellm's top-level `reasoning_tokens`);
    None where the server reports none."""
    if not usage:
        return None
    details = usage.get("completion_tokens_details")
    value = details.get("reasoning_tokens") if isinstance(details, Mapping) else getattr(details, "reasoning_tokens", None)
    if value is None:
        value = usage.get("reasoning_tokens")
    try:
        return None if value is None else int(value)
    except (TypeError, ValueError):
        return None
