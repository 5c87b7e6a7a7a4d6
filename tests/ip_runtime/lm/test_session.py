"""`ip_runtime.lm.session`: `make_adapter` picks the typed JSON or DSPy's chat adapter; `configure_cache` moves DSPy's
cache to a directory only when caching with one; `open_session` builds the model through `lm_factory` or `build_lm`
(``cache=false`` reaching the model), its `context` sets the LM, the adapter and the transcript tags of every call
in it, and a model that cannot be built is an `LMConfigError` naming what to set, with the transcript closed."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import dspy
import pytest
from support.scripted import scripted_factory, scripted_lm

from ip_runtime.lm import (
    LMConfigError,
    TypedJSONAdapter,
    load_settings,
    read_transcript,
)
from ip_runtime.lm.session import Session, configure_cache, make_adapter, open_session

VLLM = {**load_settings("vllm").model_dump(), "api_base": "http://127.0.0.1:9/v1", "model": "hosted_vllm/m"}


class QA(dspy.Signature):
    """Answer the question."""

    question: str = dspy.InputField()
    answer: str = dspy.OutputField()


@pytest.fixture
def cache_calls(monkeypatch):
    """DSPy's `configure_cache` recorded, not run: a real disk cache opens 16 SQLite shards (about a second)."""
    calls = []
    monkeypatch.setattr(dspy, "configure_cache", lambda **kw: calls.append(kw))
    return calls


def test_make_adapter_json_is_typed_and_anything_else_is_chat():
    assert type(make_adapter("json")) is TypedJSONAdapter
    assert type(make_adapter("chat")) is dspy.ChatAdapter


def test_configure_cache_moves_the_cache_to_its_directory(tmp_path, cache_calls):
    configure_cache(True, tmp_path / "cache")
    assert cache_calls == [{"enable_disk_cache": True, "enable_memory_cache": True,
                            "disk_cache_dir": str(tmp_path / "cache")}]


@pytest.mark.parametrize("cache, cache_dir", [(False, "/tmp/somewhere"), (True, None), (True, "")])
def test_configure_cache_leaves_the_cache_without_a_directory_or_without_caching(cache, cache_dir, cache_calls):
    configure_cache(cache, cache_dir)
    assert cache_calls == []


def test_opening_a_session_configures_the_cache_first(tmp_path, cache_calls):
    def factory(writer):
        assert cache_calls, "the model was built before the cache was configured"
        return scripted_lm(lambda s, x: {"answer": "ok"}, writer)[0]

    open_session(lm=None, transcripts=tmp_path / "t.jsonl", cache=True, cache_dir=str(tmp_path / "c"),
                 adapter="json", lm_factory=factory).close()
    assert cache_calls == [{"enable_disk_cache": True, "enable_memory_cache": True, "disk_cache_dir": str(tmp_path / "c")}]


def test_a_session_from_a_factory_tags_every_call_of_its_context(tmp_path):
    path = tmp_path / "run" / "transcripts.jsonl"
    session = open_session(lm=None, transcripts=path, cache=False, cache_dir=None, adapter="json",
                           lm_factory=scripted_factory(lambda step, x: {"answer": f"{step}: {x['question']}"}))
    assert isinstance(session, Session) and type(session.adapter) is TypedJSONAdapter
    assert session.writer.path == path and session.lm.lm_name == "scripted"
    with session.context(episode="bw-p01", step="plan"):
        assert dspy.settings.lm is session.lm and dspy.settings.adapter is session.adapter
        out = dspy.Predict(QA)(question="where is a?")
    assert dspy.settings.lm is not session.lm  # only inside the context
    session.close()
    assert out.answer == "plan: where is a?"
    (line,) = read_transcript(path)
    assert line["tags"] == {"episode": "bw-p01", "step": "plan"} and line["lm"] == "scripted"


def test_the_factory_is_handed_the_sessions_writer(tmp_path):
    seen = []

    def factory(writer):
        seen.append(writer)
        return scripted_lm(lambda s, x: {"answer": "ok"}, writer)[0]

    session = open_session(lm="ignored", transcripts=tmp_path / "t.jsonl", cache=True, cache_dir=None, adapter="chat",
                           lm_factory=factory)
    assert seen == [session.writer] and type(session.adapter) is dspy.ChatAdapter
    session.close()


@pytest.mark.parametrize("cache", [True, False])
def test_a_built_model_caches_only_when_the_session_does(cache, tmp_path):
    session = open_session(lm=VLLM, transcripts=tmp_path / "t.jsonl", cache=cache, cache_dir=None, adapter="json")
    assert (session.lm.model, session.lm.lm_name, session.lm.cache) == ("hosted_vllm/m", "vllm", cache)
    assert session.lm.kwargs["api_base"] == "http://127.0.0.1:9/v1"
    session.close()
    assert not (tmp_path / "t.jsonl").exists()  # nothing called: nothing written


def test_a_model_that_cannot_be_built_names_what_to_set_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.delenv("OPENAI_API_KEY", raising=False)
    path = tmp_path / "t.jsonl"
    with pytest.raises(LMConfigError, match="OPENAI_API_KEY"):
        open_session(lm="openai", transcripts=path, cache=True, cache_dir=None, adapter="json")
    assert not path.exists()
    with pytest.raises(LMConfigError, match="choose one of"):
        open_session(lm="no-such-model", transcripts=path, cache=True, cache_dir=None, adapter="json")


def test_a_failing_factory_closes_the_transcript_it_was_given(tmp_path):
    seen = []

    def factory(writer):
        seen.append(writer)
        writer.write({"note": "before the failure"})
        raise LMConfigError("lm.path: set it")

    with pytest.raises(LMConfigError, match="lm.path: set it"):
        open_session(lm=None, transcripts=tmp_path / "t.jsonl", cache=True, cache_dir=None, adapter="json",
                     lm_factory=factory)
    (writer,) = seen
    assert writer._file.closed  # the handle the failed setup opened is not left open
    assert list(read_transcript(tmp_path / "t.jsonl")) == [{"note": "before the failure"}]
