"""A scripted stand-in for llama_cpp.Llama, for the embedded engine, recording, replay and transcript tests: `FakeLlama`
answers create_chat_completion with a JSON echo of the question, fixed usage and a chosen finish reason, recording every
call and the most calls that overlapped; `fake_lm` wraps it in the framework's TranscribedLM (no cache), and `Echo` is a
one-field signature to ask it."""

from __future__ import annotations

import json
import os
import threading
import time

import dspy

from ip_runtime.lm import (
    AsyncLlamaCppEngine,
    LlamaCppEngine,
    TranscribedLM,
    TranscriptWriter,
)

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")


class Echo(dspy.Signature):
    """Answer the question."""

    question: str = dspy.InputField()
    answer: str = dspy.OutputField()

class FakeLlama:
    """llama_cpp.Llama's create_chat_completion, scripted; records calls and overlapping entries."""

    def __init__(self, finish_reason: str | None = "stop", delay: float = 0.0) -> None:
        self.calls: list[dict] = []
        self.finish_reason = finish_reason
        self.delay = delay
        self.active = 0
        self.max_active = 0
        self._count_lock = threading.Lock()

    def create_chat_completion(self, messages, **kwargs):
        with self._count_lock:
            self.active += 1
            self.max_active = max(self.max_active, self.active)
        try:
            time.sleep(self.delay)
            self.calls.append({"messages": messages, **kwargs})
            question = messages[-1]["content"].splitlines()[-1] if messages else ""
            content = json.dumps({"answer": f"echo {len(self.calls)}: {question[:30]}"})
            return {"id": "fake-1", "choices": [{"message": {"role": "assistant", "content": content},
                                                 "finish_reason": self.finish_reason}],
                    "usage": {"prompt_tokens": 11, "completion_tokens": 7, "total_tokens": 18}}
        finally:
            with self._count_lock:
                self.active -= 1

def fake_lm(llama: FakeLlama, transcript: TranscriptWriter | None = None, **kwargs) -> TranscribedLM:
    engine = LlamaCppEngine(llama=llama)
    return TranscribedLM("local/fake", engine=engine, async_engine=AsyncLlamaCppEngine(engine),
                         transcript=transcript, lm_name="fake", **{"cache": False, **kwargs})
