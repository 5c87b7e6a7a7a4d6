"""`ip_runtime.lm.transcripts`: transcript files and meters. Tags and usage meters follow DSPy's worker threads; the
reader skips a torn last line and a line that is not valid UTF-8, the writer never glues onto a torn line, and secrets
are masked in every line; a scripted run writes each call with its step and episode tags and its typed answer."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import dspy
from support.configs import composed
from support.fake_llama import Echo, FakeLlama, fake_lm
from support.scripted import oracle_factory

from ip_runtime.lm import (
    TranscriptWriter,
    UsageMeter,
    build_lm,
    read_transcript,
    transcript_context,
)
from ip_runtime.run.job import run


def test_transcript_reader_skips_an_invalid_utf8_line(tmp_path: Path) -> None:
    from ip_runtime.lm import read_transcript

    path = tmp_path / "transcripts.jsonl"
    path.write_bytes(b'{"a": 1}\n{"b": "\xe2\x82"}\n{"c": 3}\n')
    assert read_transcript(path) == [{"a": 1}, {"c": 3}]


def test_tags_and_meters_follow_dspy_worker_threads(tmp_path):
    path = tmp_path / "t.jsonl"
    lm = fake_lm(FakeLlama(), TranscriptWriter(path))
    examples = [dspy.Example(question=f"q{i}").with_inputs("question") for i in range(4)]
    with dspy.context(lm=lm, adapter=dspy.JSONAdapter()), UsageMeter() as usage:
        with transcript_context(episode="ep"):
            dspy.Predict(Echo).batch(examples, num_threads=2, timeout=0)
    assert usage.lm_calls == 4
    assert all(r["tags"] == {"episode": "ep"} for r in read_transcript(path))

def test_transcript_reader_skips_a_partial_last_line(tmp_path):
    path = tmp_path / "t.jsonl"
    writer = TranscriptWriter(path)
    threads = [threading.Thread(target=writer.write, args=({"i": i, "text": "x" * 5000},)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    with open(path, "a") as f:
        f.write('{"i": 99, "trunc')
    assert sorted(r["i"] for r in read_transcript(path)) == list(range(8))

def test_transcripts_carry_no_secret(tmp_path, monkeypatch):
    secret = "sk-test-DO-NOT-WRITE-0123456789abcdef"
    monkeypatch.setenv("OPENAI_API_KEY", secret)
    path = tmp_path / "t.jsonl"
    lm = fake_lm(FakeLlama(), TranscriptWriter(path))
    lm(f"my key is {secret}")  # a key leaked into a prompt is masked too
    openai = build_lm("openai", transcript=TranscriptWriter(path))
    assert openai.kwargs["api_key"] == secret  # handed to the client ...
    openai.transcript.write({"kwargs": openai.kwargs, "headers": {"Authorization": f"Bearer {secret}"}})
    text = path.read_text()
    assert secret not in text and "***" in text  # ... but never written

def test_transcript_writer_never_glues_a_line_onto_a_torn_one(tmp_path):
    path = tmp_path / "t.jsonl"
    path.write_text('{"a": 1}\n{"b": ')  # a kill mid-line
    w = TranscriptWriter(path)
    w.write({"c": 3})
    w.close()
    assert [json.loads(x) for x in path.read_text().splitlines() if x.startswith('{"a"') or x.startswith('{"c"')] \
        == [{"a": 1}, {"c": 3}]
    assert [r for r in read_transcript(path)] == [{"a": 1}, {"c": 3}]


def test_inverse_answers_in_the_transcript_are_typed_fields(tmp_path):
    run(composed(["count=1", f"run_dir={tmp_path}"]), lm_factory=oracle_factory("blocksworld"))
    lines = read_transcript(tmp_path / "transcripts.jsonl")
    by_step = {}
    for line in lines:
        by_step.setdefault(line["tags"]["step"], []).append(json.loads(line["response"]))
        assert line["tags"]["episode"].startswith("blocksworld/n3/p01/inverse_prompt/")
    inv = by_step["invert_action"][0]
    assert isinstance(inv["inverse_action"], str) and isinstance(inv["inverted_state"], list)
    assert isinstance(by_step["diff_states"][0]["difference"], list)
