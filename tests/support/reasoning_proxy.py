"""A loopback proxy that makes any OpenAI-compatible server answer the way reasoning servers do.

It forwards each ``POST /v1/chat/completions`` to `upstream` (a real llama-cpp-python server, or the
canned `LoopbackLLM`) and rewrites the answer in one of the forms reasoning models arrive in:

- ``think_tags``: ``<think>…</think>`` before the answer in ``content`` (R1 distills, Qwen3, on a server
  without a reasoning parser);
- ``reasoning_content``: the thinking in ``message.reasoning_content`` and its token count in
  ``usage.completion_tokens_details.reasoning_tokens``, added to ``completion_tokens`` as OpenAI counts it
  (vLLM with ``--reasoning-parser``, DeepSeek's API);
- ``open_in_prompt``: thinking then ``</think>`` before the answer, no opening tag (DeepSeek-R1's chat
  template opens the block in the prompt, so a server without a parser sends only the close);
- ``plain``: the upstream answer unchanged.

The thinking is a decoy on purpose: it holds a JSON object with every field of the step's answer set to a
wrong value (`DECOY`), so a client that parsed thinking as the answer would get other fields. Upstream answers
are kept by request body, so the same request gets the same answer in every form (the same model, with and
without thinking), and `upstream_requests` counts what really reached the model.

Binds 127.0.0.1 on a free port; stops with the block (or `stop()`). Used by the LM recording, replay and
thinking tests, `support.thinking`, and the served-model-with-thinking system test.
"""

from __future__ import annotations

import json
import threading
import urllib.request
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

__all__ = ["ReasoningProxy", "thought_for", "REASONING_TOKENS"]

REASONING_TOKENS = 37  # reported per answer in the reasoning_content form
DECOY = {"action": "(decoy-action)", "feasible": False, "verdict": False, "state": ["(decoy)"], "reason": "decoy"}


def thought_for(number: int) -> str:
    """The thinking of the proxy's answer number `number` (1-based)."""
    return (f"Thought {number}: let me reason step by step before I answer.\n"
            f"A first draft, which I will not submit: {json.dumps(DECOY)}\n"
            "Checking the preconditions again, the draft is wrong; the real answer follows.")


class ReasoningProxy:
    def __init__(self, upstream: str, form: str = "plain", timeout_s: float = 1800.0) -> None:
        self.upstream = upstream.rstrip("/")  # http://127.0.0.1:PORT/v1
        self.form = form
        self.timeout_s = timeout_s
        self.answers: dict[str, dict[str, Any]] = {}  # request body -> upstream reply
        self.upstream_requests = 0
        self.served = 0
        self.thoughts: list[str] = []  # the thinking of each answer served in a thinking form
        self._lock = threading.Lock()
        self._server: ThreadingHTTPServer | None = None

    @property
    def api_base(self) -> str:
        assert self._server is not None
        return f"http://127.0.0.1:{self._server.server_address[1]}/v1"

    def _upstream(self, path: str, body: bytes) -> dict[str, Any]:
        key = json.dumps(json.loads(body), sort_keys=True)
        with self._lock:
            if key in self.answers:
                return json.loads(json.dumps(self.answers[key]))
        request = urllib.request.Request(self.upstream + path.removeprefix("/v1"), data=body,
                                         headers={"Content-Type": "application/json"}, method="POST")
        with urllib.request.urlopen(request, timeout=self.timeout_s) as reply:
            answer = json.loads(reply.read())
        with self._lock:
            self.upstream_requests += 1
            self.answers[key] = answer
        return json.loads(json.dumps(answer))

    def rewrite(self, answer: dict[str, Any]) -> dict[str, Any]:
        if self.form == "plain":
            return answer
        with self._lock:
            self.served += 1
            thought = thought_for(self.served)
            self.thoughts.append(thought)
        for choice in answer.get("choices") or []:
            message = choice.setdefault("message", {})
            if self.form == "think_tags":
                message["content"] = f"<think>\n{thought}\n</think>\n\n{message.get('content') or ''}"
            elif self.form == "open_in_prompt":
                message["content"] = f"{thought}\n</think>\n\n{message.get('content') or ''}"
            elif self.form == "reasoning_content":
                message["reasoning_content"] = thought
            else:
                raise ValueError(f"unknown form {self.form!r}")
        if self.form == "reasoning_content":
            usage = answer.setdefault("usage", {})
            usage["completion_tokens"] = int(usage.get("completion_tokens") or 0) + REASONING_TOKENS
            usage["total_tokens"] = int(usage.get("total_tokens") or 0) + REASONING_TOKENS
            usage["completion_tokens_details"] = {"reasoning_tokens": REASONING_TOKENS}
        return answer

    def start(self) -> ReasoningProxy:
        proxy = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:
                pass

            def do_GET(self) -> None:  # /v1/models, for clients that look
                with urllib.request.urlopen(proxy.upstream + self.path.removeprefix("/v1"), timeout=30) as reply:
                    data = reply.read()
                self._send(200, data)

            def do_POST(self) -> None:
                body = self.rfile.read(int(self.headers.get("Content-Length") or 0))
                try:
                    answer = proxy.rewrite(proxy._upstream(self.path, body))
                except Exception as exc:  # noqa: BLE001 - the client sees a server error, as from a real one
                    self._send(502, json.dumps({"error": {"message": str(exc)}}).encode())
                    return
                self._send(200, json.dumps(answer).encode())

            def _send(self, status: int, data: bytes) -> None:
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

        self._server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        threading.Thread(target=self._server.serve_forever, daemon=True).start()
        return self

    def stop(self) -> None:
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()

    def __enter__(self) -> ReasoningProxy:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()
