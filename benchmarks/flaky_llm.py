"""A loopback OpenAI-compatible endpoint that fails like a real one under load, for tests and benchmarks.

It answers ``/v1/chat/completions`` with the well-typed answers of `loopback_llm.answer_for` (the answers
parse; they are not meant to be right), and before answering draws a fault for each request from a seeded
generator, in the order the requests arrive:

- ``"429"``: HTTP 429 with ``Retry-After: 1`` (a rate limit);
- ``"500"``: HTTP 500 (a server error);
- ``"stall"``: holds the request for ``stall_s`` seconds before answering (past the client's timeout);
- ``"reset"``: closes the connection with a TCP reset, no response;
- ``"truncate"``: sends the headers of a whole answer and half of its body, then closes the connection;
- ``"garbage"``: answers HTTP 200 with text that is no JSON at all: the model's answer is bad, the endpoint
  is fine (a result, not an infrastructure error).

``rates`` gives each fault's probability (the rest is answered, HTTP 200); ``script`` (a list of faults or
None) is consumed first, for a test that needs an exact sequence. Every request that reaches a handler is
counted in ``requests`` (and per fault in ``by_fault``), whatever happens to it, so a test can compare the
requests its records count with those the server saw.

For tests that decide by events, not by time: ``hold()`` makes every following request wait inside the
server, ``allow(n)`` lets n more of them through, ``release()`` lets all through from then on;
``wait_held(k)`` returns once k requests are waiting (the client is then in the middle of an episode).

Safety as `loopback_llm.LoopbackLLM`: 127.0.0.1 only, a free port (or the one given), and it stops itself
after ``lifetime_s`` seconds.

    with FlakyLLM(rates={"429": 0.25, "500": 0.10, "stall": 0.08, "reset": 0.05, "truncate": 0.05}, seed=0) as srv:
        ... lm=vllm lm.api_base={srv.api_base} lm.timeout_s=2 ...
"""

from __future__ import annotations

import json
import random
import socket
import struct
import threading
from collections import Counter
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

from loopback_llm import _reply, answer_for

__all__ = ["FAULTS", "ISSUE_18_RATES", "FlakyLLM", "refused_api_base"]

FAULTS = ("429", "500", "stall", "reset", "truncate", "garbage")
# the endpoint of issue 18: 25 % rate limits, 10 % server errors, 8 % stalls, 5 % resets, 5 % truncated bodies
ISSUE_18_RATES = {"429": 0.25, "500": 0.10, "stall": 0.08, "reset": 0.05, "truncate": 0.05}


class FlakyLLM:
    def __init__(self, rates: dict[str, float] | None = None, seed: int = 0, *, script: list[str | None] | None = None,
                 stall_s: float = 30.0, port: int = 0, plan_length: int = 3, lifetime_s: float = 900.0) -> None:
        unknown = set(rates or {}) - set(FAULTS)
        if unknown:
            raise ValueError(f"unknown fault(s) {sorted(unknown)}: choose from {FAULTS}")
        if sum((rates or {}).values()) > 1:
            raise ValueError("fault rates add up to more than 1")
        self.rates = dict(rates or {})
        self.script = list(script or [])
        self.stall_s = stall_s
        self.plan_length = plan_length
        self.lifetime_s = lifetime_s
        self.requests = 0
        self.by_fault: Counter[str] = Counter()
        self._port = port
        self._rng = random.Random(seed)
        self._lock = threading.Lock()
        self._held = threading.Condition(self._lock)
        self._allowance: int | None = None  # requests that may still pass; None: all
        self._waiting = 0
        self._stop = threading.Event()
        self._server: ThreadingHTTPServer | None = None
        self._timer: threading.Timer | None = None

    # ------------------------------------------------------------------ addresses
    @property
    def port(self) -> int:
        assert self._server is not None, "not started"
        return self._server.server_address[1]

    @property
    def api_base(self) -> str:
        return f"http://127.0.0.1:{self.port}/v1"

    # ------------------------------------------------------------------ events for tests
    def hold(self) -> None:
        """Every request from now on waits in the server until `allow()` or `release()`."""
        with self._lock:
            self._allowance = 0

    def allow(self, n: int = 1) -> None:
        """Let n more held requests through."""
        with self._lock:
            self._allowance = (self._allowance or 0) + n
            self._held.notify_all()

    def release(self) -> None:
        with self._lock:
            self._allowance = None
            self._held.notify_all()

    def wait_held(self, k: int = 1, arrived: int = 0, timeout: float = 300.0) -> bool:
        """True once at least k requests are waiting in `hold()` and at least `arrived` requests have come in
        in all (a client with one request at a time: the `arrived`-th is the one held); False after `timeout`
        (a broken test, never a normal outcome)."""
        with self._lock:
            return self._held.wait_for(lambda: self._waiting >= k and self.requests >= arrived, timeout)

    # ------------------------------------------------------------------ faults
    def _draw(self) -> str | None:
        if self.script:
            return self.script.pop(0)
        x = self._rng.random()
        for fault in FAULTS:
            p = self.rates.get(fault, 0.0)
            if x < p:
                return fault
            x -= p
        return None

    def start(self) -> "FlakyLLM":
        srv = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"
            disable_nagle_algorithm = True

            def log_message(self, *args: Any) -> None:
                pass

            def _send(self, code: int, obj: dict, headers: dict[str, str] | None = None, cut: bool = False) -> None:
                data = json.dumps(obj).encode()
                self.send_response(code)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                for k, v in (headers or {}).items():
                    self.send_header(k, v)
                self.end_headers()
                if cut:  # half the body, then the connection goes away: a truncated answer
                    self.wfile.write(data[: len(data) // 2])
                    self.wfile.flush()
                    self.close_connection = True
                    self.connection.shutdown(socket.SHUT_RDWR)
                    return
                self.wfile.write(data)

            def _reset(self) -> None:
                self.close_connection = True
                self.connection.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
                self.connection.close()  # RST, no response

            def do_GET(self) -> None:
                self._send(200, {"object": "list", "data": [{"id": "loopback", "object": "model"}]})

            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                raw = self.rfile.read(length) if length else b"{}"
                with srv._lock:
                    srv.requests += 1
                    number = srv.requests
                    fault = srv._draw()
                    srv.by_fault[fault or "ok"] += 1
                    if srv._allowance == 0:
                        srv._waiting += 1
                        srv._held.notify_all()
                        srv._held.wait_for(lambda: srv._allowance != 0 or srv._stop.is_set())
                        srv._waiting -= 1
                    if srv._allowance:
                        srv._allowance -= 1
                try:
                    body = json.loads(raw)
                except json.JSONDecodeError:
                    self._send(400, {"error": {"message": "bad JSON"}})
                    return
                try:
                    if fault == "429":
                        self._send(429, {"error": {"message": "flaky: rate limited", "type": "rate_limit"}},
                                   {"Retry-After": "1"})
                    elif fault == "500":
                        self._send(500, {"error": {"message": "flaky: scripted server error"}})
                    elif fault == "reset":
                        self._reset()
                    else:
                        if fault == "stall":
                            srv._stop.wait(srv.stall_s)
                        content = "no JSON here, sorry" if fault == "garbage" else answer_for(body, srv.plan_length)
                        prompt_tokens = sum(len(str(m.get("content", ""))) for m in body.get("messages", [])) // 4
                        self._send(200, _reply("openai", number, body.get("model", "loopback"), content,
                                               prompt_tokens, max(1, len(content) // 4)), cut=fault == "truncate")
                except OSError:  # the client gave up (a timeout) or the connection is gone: nothing to send
                    self.close_connection = True

        self._server = ThreadingHTTPServer(("127.0.0.1", self._port), Handler)
        self._server.daemon_threads = True
        threading.Thread(target=self._server.serve_forever, name="flaky-llm", daemon=True).start()
        self._timer = threading.Timer(self.lifetime_s, self.stop)
        self._timer.daemon = True
        self._timer.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self.release()
        if self._timer is not None:
            self._timer.cancel()
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._server = None

    def __enter__(self) -> "FlakyLLM":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def refused_api_base() -> str:
    """An address on 127.0.0.1 where nothing listens: every connection is refused at once."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    return f"http://127.0.0.1:{port}/v1"
