"""One run setup, shared by `ip-run` and `ip-optimize`: DSPy's cache, the adapter, the LM and its transcript.

    session = open_session(lm=cfg.lm, transcripts=run_dir / "transcripts.jsonl", cache=True, cache_dir=None,
                           adapter="json")
    with session.context(episode=key):        # dspy.context(lm, adapter) + transcript tags
        program(...)
    session.close()

`lm_factory(writer)` replaces `build_lm(lm, transcript=writer)` (tests plug in scripted models).
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import dspy

from ip_runtime.lm import TranscriptWriter, TypedJSONAdapter, build_lm, transcript_context

__all__ = ["Session", "open_session", "make_adapter"]


def make_adapter(kind: str) -> dspy.Adapter:
    """`json`: typed answers with a JSON schema (constrained decoding; `lm.repair` re-asks); `chat`: DSPy's
    ChatAdapter."""
    return TypedJSONAdapter() if kind == "json" else dspy.ChatAdapter()


def configure_cache(cache: bool, cache_dir: str | None) -> None:
    if cache and cache_dir:
        dspy.configure_cache(enable_disk_cache=True, enable_memory_cache=True, disk_cache_dir=str(cache_dir))


@dataclass
class Session:
    lm: dspy.LM
    adapter: dspy.Adapter
    writer: TranscriptWriter

    @contextlib.contextmanager
    def context(self, **tags: Any) -> Iterator[None]:
        with dspy.context(lm=self.lm, adapter=self.adapter), transcript_context(**tags):
            yield

    def close(self) -> None:
        self.writer.close()


def open_session(*, lm: Any, transcripts: str | Path, cache: bool, cache_dir: str | None, adapter: str,
                 lm_factory: Callable[[TranscriptWriter], dspy.LM] | None = None) -> Session:
    """Configure the cache and build the model (keys checked) before anything is written."""
    configure_cache(cache, cache_dir)
    writer = TranscriptWriter(transcripts)
    try:
        model = lm_factory(writer) if lm_factory else build_lm(lm, transcript=writer, **({} if cache else {"cache": False}))
    except BaseException:
        writer.close()
        raise
    return Session(model, make_adapter(adapter), writer)
