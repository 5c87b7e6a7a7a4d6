"""Typed calls on the wire, for the LM tests (adapter, build, recording, replay, structured output): `NextAction` (a
pattern-typed action, a bounded list of blocks, a bool) and `call`, one typed call through a conf/lm config to a
loopback recorder, giving the route, the body the server received, the transcript line and any parse error; `Step` and
`ask`, one lm=vllm call to a given api_base; `_probe`, a call's usage and error; the `recorder` and `upstream` fixtures
(a `LoopbackLLM`; `upstream` skipped without a usable loopback); `CAP`, `TEMPERATURE` and `ACTION`, what the checks
expect."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Literal

import dspy
import pytest
from dspy.utils.exceptions import AdapterParseError

from support.netutil import NO_LOOPBACK, loopback_ok

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.lm import (  # noqa: E402
    TranscriptWriter,
    TypedJSONAdapter,
    UsageMeter,
    build_lm,
    read_transcript,
)
from signatures.vocab import bounded_list_type, pattern_type  # noqa: E402
from support.loopback import LoopbackLLM  # noqa: E402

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

@pytest.fixture
def recorder():
    with LoopbackLLM(delay_s=0.0, lifetime_s=120) as srv:
        yield srv

def _probe(lm) -> Any:
    with dspy.context(lm=lm, adapter=TypedJSONAdapter()), UsageMeter() as usage:
        try:
            dspy.Predict(NextAction)(state="b1 on b2")
            error = None
        except Exception as exc:  # noqa: BLE001 - the test inspects it
            error = exc
    return usage.as_dict(), error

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
