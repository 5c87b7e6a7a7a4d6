"""A loopback OpenAI-compatible chat endpoint that answers after a fixed delay (for benchmarks and tests).

It reads the output fields DSPy asks for (the JSON schema in ``response_format`` when one is sent, else
the "Your output fields are:" list of the system prompt) and answers each with a well-typed value:
``true`` for a verdict, an empty list for a list (the request's current state where a state needs atoms),
``ok`` for a reason, and for an action one of the
allowed actions (from a Literal, or built from the field's pattern and the domain's arities; chosen by
a hash of the request) until the request lists `plan_length` previous actions, then ``(done)``. The answers are not meant to be right, only to parse, so the episode loop runs
its usual course and every request costs one round trip of ``delay_s``.

It speaks three wire formats, so one recorder checks what every conf/lm/*.yaml sends: OpenAI's
``/v1/chat/completions`` (OpenAI, vLLM, llama.cpp servers), Ollama's native ``/api/chat`` and Gemini's
``/v1beta/models/<model>:generateContent``. Every request body is kept in ``requests_seen`` (path, body),
and ``faults`` scripts failures in order: ``"500"`` answers HTTP 500, ``"hang"`` holds the request for
``hang_s`` seconds before answering (a client with a shorter timeout gives up while the server "computes"),
``"garbage"`` answers text that is no JSON at all. ``hold(body)``, when given, is asked about every request
(after it is counted and kept): a request it returns True for is held, ``holding`` set, until
``release()`` (or `stop()`), so a test can act at a known point while the client waits for an answer.

Safety: binds 127.0.0.1 on a free port, serves at most ``max_requests`` requests, and shuts itself down
after ``lifetime_s`` seconds whatever happens (a daemon timer), so a forgotten server cannot linger.

    with LoopbackLLM(delay_s=0.2) as srv:
        ... lm=vllm lm.api_base={srv.api_base} ...
"""

from __future__ import annotations

import ast
import json
import re
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Callable

__all__ = ["LlamaCppServer", "LoopbackLLM", "answer_for", "free_port"]

_FIELD = re.compile(r"^\d+\. `(\w+)` \((.+?)\):(?: |$)", re.M)
_PREVIOUS = re.compile(r"\[\[ ## previous_actions ## \]\]\n(.*?)(?:\n\n|\Z)", re.S)


def _choose(options: list, done: bool, salt: int) -> Any:
    if not options:
        return ""
    if "(done)" in options and (done or len(options) == 1):
        return "(done)"
    real = [o for o in options if o != "(done)"]
    return real[salt % len(real)]


def _value(name: str, type_: str, done: bool = True, salt: int = 0) -> Any:
    t = type_.strip()
    if t.startswith("Literal["):
        try:
            options = ast.literal_eval("[" + t[len("Literal["):-1] + "]")
        except (ValueError, SyntaxError):
            options = []
        return _choose(options, done, salt)
    if t == "bool":
        return True
    if t.startswith(("list", "List", "tuple")):
        return []
    if t in ("int", "float"):
        return 0
    if t.startswith(("dict", "Dict")):
        return {}
    if name == "action" or name.endswith("_action"):
        return "(done)"
    return "ok"


_GROUP = re.compile(r"\(([\w\-|]+)\)")
_SIGNATURE = re.compile(r"^\((\S+)((?: \?\S+)*)\): needs", re.M)


def _from_pattern(pattern: str, done: bool, salt: int, arities: dict[str, int]) -> str | None:
    """An action matching a pattern such as ``^\\((pickup|stack|done)( (b1|b2)){0,2}\\)$``."""
    groups = _GROUP.findall(pattern)
    if len(groups) < 2:
        return None
    names, objects = groups[0].split("|"), groups[1].split("|")
    real = [n for n in names if n != "done"]
    if (done and "done" in names) or not real:
        return "(done)"
    name = real[salt % len(real)]
    k = arities.get(name, 1)
    args = [objects[(salt // (7 * (i + 1))) % len(objects)] for i in range(k)]
    return "(" + " ".join([name, *args]) + ")"


def _from_schema(schema: dict, done: bool = True, salt: int = 0,
                 arities: dict[str, int] | None = None, fill: list[str] | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, prop in (schema.get("properties") or {}).items():
        enum = prop.get("enum")
        if enum is None and isinstance(prop.get("anyOf"), list):
            enum = next((p["enum"] for p in prop["anyOf"] if "enum" in p), None)
        kind = prop.get("type")
        if enum:
            out[name] = _choose(enum, done, salt)
        elif kind == "boolean":
            out[name] = True
        elif kind == "array":
            out[name] = _array(prop, fill)
        elif kind in ("integer", "number"):
            out[name] = 0
        elif kind == "object":
            out[name] = {}
        else:
            action = _from_pattern(prop.get("pattern", ""), done, salt, arities or {})
            out[name] = action if action is not None else _value(name, "str", done, salt)
    return out


def _array(schema: dict, fill: list[str] | None) -> list:
    """An empty list, or where the schema wants items (a state needs at least one atom) the atoms of the
    request's current state: well-formed, so the answer parses."""
    k = int(schema.get("minItems") or 0)
    return list((fill or [])[:max(k, 1)]) if k else []


_STATE = re.compile(r"\[\[ ## (?:current_state|state|initial_state) ## \]\]\n(\[.*?\])(?:\n|\Z)", re.S)


def _state_atoms(text: str) -> list[str]:
    m = _STATE.search(text)
    if not m:
        return []
    try:
        atoms = json.loads(m.group(1))
    except json.JSONDecodeError:
        return []
    return [a for a in atoms if isinstance(a, str)]


def _prompt_schemas(text: str) -> dict[str, dict]:
    """The JSON schema JSONAdapter notes beside each output field ("must adhere to the JSON schema: ...")."""
    m = re.search(r"Outputs will be a JSON object with the following fields\.\n\n(\{.*?\n\})\n", text, re.S)
    if not m:
        return {}
    try:
        notes = json.loads(m.group(1))
    except json.JSONDecodeError:
        return {}
    out = {}
    for key, note in notes.items():
        if isinstance(note, str) and "JSON schema: " in note:
            try:
                out[key] = json.loads(note.split("JSON schema: ", 1)[1])
            except json.JSONDecodeError:
                pass
    return out


def _previous_actions(messages: list[dict]) -> int:
    last = next((m.get("content") for m in reversed(messages) if m.get("role") == "user"), "") or ""
    m = _PREVIOUS.search(last if isinstance(last, str) else "")
    if not m:
        return 0
    try:
        return len(json.loads(m.group(1)))
    except (json.JSONDecodeError, TypeError):
        return 0


def _gemini_as_chat(body: dict) -> dict:
    """A Gemini generateContent body as an OpenAI-style one (messages, response_format)."""
    def text(content: dict) -> str:
        return "".join(str(p.get("text", "")) for p in (content or {}).get("parts") or [] if isinstance(p, dict))

    messages = []
    if body.get("system_instruction") or body.get("systemInstruction"):
        messages.append({"role": "system", "content": text(body.get("system_instruction") or body["systemInstruction"])})
    for content in body.get("contents") or []:
        messages.append({"role": "assistant" if content.get("role") == "model" else "user", "content": text(content)})
    config = body.get("generationConfig") or {}
    schema = next((config[k] for k in ("responseJsonSchema", "response_json_schema", "responseSchema", "response_schema")
                   if isinstance(config.get(k), dict)), None)
    return {"messages": messages, "response_format": {"type": "json_schema", "json_schema": {"schema": schema}}
            if isinstance(schema, dict) else None}


def _schema_in(body: dict) -> dict | None:
    """The JSON schema a request carries, in whichever place its provider puts it."""
    rf = body.get("response_format") or {}
    if isinstance(rf, dict):
        schema = (rf.get("json_schema") or {}).get("schema") or rf.get("schema")
        if isinstance(schema, dict):
            return schema
    for key in ("format", "guided_json"):  # Ollama's native API; vLLM's extra parameter
        if isinstance(body.get(key), dict):
            return body[key]
    structured = body.get("structured_outputs") or {}
    return structured.get("json") if isinstance(structured, dict) and isinstance(structured.get("json"), dict) else None


def answer_for(body: dict, plan_length: int = 3) -> str:
    """The assistant's text for one chat request body (JSON or DSPy's chat format)."""
    messages = body.get("messages") or []
    text = "\n".join(m.get("content") or "" for m in messages if isinstance(m.get("content"), str))
    done = _previous_actions(messages) >= plan_length
    salt = sum(text.encode()) if text else 0
    arities = {name: len(params.split()) for name, params in _SIGNATURE.findall(text)}
    rf = body.get("response_format") or body.get("format") or body.get("guided_json") or {}
    schema = _schema_in(body)
    fill = _state_atoms(text)
    if schema:
        fields = _from_schema(schema, done, salt, arities, fill)
    else:
        section = text.split("Your output fields are:", 1)[-1].split("All interactions will be structured", 1)[0]
        notes = _prompt_schemas(text)
        fields = {}
        for m in _FIELD.finditer(section):
            name, type_ = m.group(1), m.group(2)
            note = notes.get(name) or {}
            action = None
            if not type_.startswith(("Literal[", "list", "bool")) and note.get("type") == "string":
                action = _from_pattern(note.get("pattern", ""), done, salt, arities)
            elif note.get("type") == "array":
                action = _array(note, fill)
            fields[name] = action if action is not None else _value(name, type_, done, salt)
    if "[[ ## completed ## ]]" in text and not rf:
        parts = [f"[[ ## {k} ## ]]\n{json.dumps(v) if not isinstance(v, str) else v}" for k, v in fields.items()]
        return "\n\n".join(parts + ["[[ ## completed ## ]]"])
    return json.dumps(fields)


def _reply(kind: str, number: int, model: str, content: str, prompt_tokens: int, completion_tokens: int) -> dict:
    """A response body in the wire format of `kind` (openai | ollama | gemini)."""
    if kind == "ollama":  # https://github.com/ollama/ollama/blob/main/docs/api.md#generate-a-chat-completion
        return {"model": model, "created_at": "2026-01-01T00:00:00Z",
                "message": {"role": "assistant", "content": content}, "done": True, "done_reason": "stop",
                "prompt_eval_count": prompt_tokens, "eval_count": completion_tokens}
    if kind == "gemini":  # https://ai.google.dev/api/generate-content#generatecontentresponse
        return {"candidates": [{"content": {"role": "model", "parts": [{"text": content}]},
                                "finishReason": "STOP", "index": 0}],
                "usageMetadata": {"promptTokenCount": prompt_tokens, "candidatesTokenCount": completion_tokens,
                                  "totalTokenCount": prompt_tokens + completion_tokens},
                "modelVersion": model or "loopback"}
    return {"id": f"loopback-{number}", "object": "chat.completion", "created": int(time.time()), "model": model,
            "choices": [{"index": 0, "finish_reason": "stop", "message": {"role": "assistant", "content": content}}],
            "usage": {"prompt_tokens": prompt_tokens, "completion_tokens": completion_tokens,
                      "total_tokens": prompt_tokens + completion_tokens}}


class LoopbackLLM:
    """A threaded HTTP server on 127.0.0.1 answering ``/v1/chat/completions`` after `delay_s`."""

    def __init__(self, delay_s: float = 0.2, max_requests: int = 10_000, lifetime_s: float = 600.0,
                 plan_length: int = 3, faults: list[str | None] | None = None, hang_s: float = 2.0,
                 hold: Callable[[dict], bool] | None = None) -> None:
        self.delay_s = delay_s
        self.hold = hold
        self.holding = threading.Event()  # set when a request is held
        self._released = threading.Event()
        self.plan_length = plan_length
        self.faults = list(faults or [])
        self.hang_s = hang_s
        self.requests_seen: list[tuple[str, dict]] = []
        self.max_requests = max_requests
        self.lifetime_s = lifetime_s
        self.requests = 0
        self.concurrent = 0
        self.max_concurrent = 0
        self._lock = threading.Lock()
        self._server: ThreadingHTTPServer | None = None
        self._thread: threading.Thread | None = None
        self._timer: threading.Timer | None = None

    @property
    def port(self) -> int:
        assert self._server is not None, "not started"
        return self._server.server_address[1]

    @property
    def api_base(self) -> str:
        return f"http://127.0.0.1:{self.port}/v1"

    @property
    def root(self) -> str:
        """The address without /v1 (Ollama's native API, Gemini's base URL)."""
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> "LoopbackLLM":
        srv = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"
            disable_nagle_algorithm = True  # headers and body go out in separate writes: no 40 ms ACK stall

            def log_message(self, *args: Any) -> None:  # quiet
                pass

            def _send(self, code: int, obj: dict) -> None:
                data = json.dumps(obj).encode()
                self.send_response(code)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_GET(self) -> None:
                if self.path.rstrip("/").endswith("/models"):
                    self._send(200, {"object": "list", "data": [{"id": "loopback", "object": "model"}]})
                else:
                    self._send(404, {"error": {"message": "not found"}})

            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length") or 0)
                raw = self.rfile.read(length) if length else b"{}"
                path = self.path.split("?", 1)[0].rstrip("/")
                kind = ("openai" if path.endswith("/chat/completions") else "ollama" if path.endswith("/api/chat")
                        else "gemini" if path.endswith(":generateContent") else None)
                if kind is None:
                    self._send(404, {"error": {"message": f"no route {self.path}"}})
                    return
                with srv._lock:
                    srv.requests += 1
                    over = srv.requests > srv.max_requests
                    fault = srv.faults.pop(0) if srv.faults else None
                    srv.concurrent += 1
                    srv.max_concurrent = max(srv.max_concurrent, srv.concurrent)
                try:
                    if over:
                        self._send(503, {"error": {"message": "loopback: request budget spent"}})
                        return
                    try:
                        body = json.loads(raw)
                    except json.JSONDecodeError:
                        self._send(400, {"error": {"message": "bad JSON"}})
                        return
                    with srv._lock:
                        srv.requests_seen.append((path, body))
                    if srv.hold is not None and not srv._released.is_set() and srv.hold(body):
                        srv.holding.set()
                        srv._released.wait(srv.lifetime_s)
                    if fault == "500":
                        self._send(500, {"error": {"message": "loopback: scripted server error"}})
                        return
                    time.sleep(srv.hang_s if fault == "hang" else srv.delay_s)
                    chat = _gemini_as_chat(body) if kind == "gemini" else body
                    content = "no JSON here, sorry" if fault == "garbage" else answer_for(chat, srv.plan_length)
                    prompt_tokens = sum(len(str(m.get("content", ""))) for m in chat.get("messages", [])) // 4
                    completion_tokens = max(1, len(content) // 4)
                    self._send(200, _reply(kind, srv.requests, body.get("model", "loopback"), content,
                                           prompt_tokens, completion_tokens))
                except (BrokenPipeError, ConnectionResetError):  # the client gave up (a timeout): nothing to send
                    pass
                finally:
                    with srv._lock:
                        srv.concurrent -= 1

        self._server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self._server.daemon_threads = True
        self._thread = threading.Thread(target=self._server.serve_forever, name="loopback-llm", daemon=True)
        self._thread.start()
        self._timer = threading.Timer(self.lifetime_s, self.stop)
        self._timer.daemon = True
        self._timer.start()
        return self

    def release(self) -> None:
        """Answer the held requests, and hold no more."""
        self._released.set()

    def stop(self) -> None:
        self.release()
        if self._timer is not None:
            self._timer.cancel()
        if self._server is not None:
            self._server.shutdown()
            self._server.server_close()
            self._server = None

    def __enter__(self) -> "LoopbackLLM":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _die_with_parent() -> None:
    """In the child, before exec: ask Linux to SIGKILL it when its parent dies, so that a killed test run
    (no finalizer runs then) cannot leave a server behind. Not SIGTERM: uvicorn would first finish the
    request in flight, minutes on a busy CPU. A no-op where prctl is unavailable."""
    try:
        import ctypes
        import signal

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


class LlamaCppServer:
    """llama-cpp-python's own OpenAI-compatible server (``python -m llama_cpp.server``) on 127.0.0.1.

    A real server process for tests and benchmarks about serving: it loads `model_path` (the shipped
    SmolLM2 GGUF by default), listens on a free port and is stopped on `stop()` / leaving the block, however
    the block ends, and by the kernel if this process dies first. `start()` waits until ``/v1/models`` answers (at most `ready_s` seconds) and raises
    with the server's last output if it does not.

        with LlamaCppServer(n_threads=2) as srv:
            ... lm=vllm lm.api_base={srv.api_base} lm.model=hosted_vllm/{srv.alias} lm.structured=json_object_schema
    """

    def __init__(self, model_path: str | None = None, *, n_threads: int = 2, n_ctx: int = 8192,
                 alias: str = "smollm2", ready_s: float = 120.0, python: str | None = None,
                 log_path: str | None = None) -> None:
        import sys

        self.model_path = model_path
        self.n_threads = n_threads
        self.n_ctx = n_ctx
        self.alias = alias
        self.ready_s = ready_s
        self.python = python or sys.executable
        self.log_path = log_path
        self.port = 0
        self._proc: Any = None
        self._log: Any = None

    @property
    def api_base(self) -> str:
        return f"http://127.0.0.1:{self.port}/v1"

    def start(self) -> "LlamaCppServer":
        import subprocess
        import tempfile
        import urllib.request

        path = self.model_path
        if path is None:
            from ip_runtime.lm.engine import smollm2_path

            path = str(smollm2_path())
        self.port = free_port()
        self._log = open(self.log_path, "w+b") if self.log_path else tempfile.TemporaryFile()  # noqa: SIM115
        self._proc = subprocess.Popen(
            [self.python, "-m", "llama_cpp.server", "--model", path, "--model_alias", self.alias,
             "--host", "127.0.0.1", "--port", str(self.port), "--n_threads", str(self.n_threads),
             "--n_ctx", str(self.n_ctx), "--seed", "0", "--verbose", "false"],
            stdout=self._log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, preexec_fn=_die_with_parent)
        deadline = time.monotonic() + self.ready_s
        while time.monotonic() < deadline:
            if self._proc.poll() is not None:
                break
            try:
                with urllib.request.urlopen(f"{self.api_base}/models", timeout=2) as reply:
                    if reply.status == 200:
                        return self
            except OSError:
                time.sleep(0.3)
        output = self.output()[-2000:]
        self.stop()
        raise RuntimeError(f"llama_cpp.server did not come up on port {self.port}: {output}")

    def output(self) -> str:
        if self._log is None:
            return ""
        self._log.flush()
        self._log.seek(0)
        return self._log.read().decode("utf-8", "replace")

    def stop(self) -> None:
        proc, self._proc = self._proc, None
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except Exception:
                proc.kill()
                proc.wait(timeout=10)
        if self._log is not None and proc is not None:
            self._log.close()
            self._log = None

    def __enter__(self) -> "LlamaCppServer":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


if __name__ == "__main__":  # serve for a while by hand: python benchmarks/loopback_llm.py [delay] [seconds]
    import sys

    delay = float(sys.argv[1]) if len(sys.argv) > 1 else 0.2
    life = float(sys.argv[2]) if len(sys.argv) > 2 else 300.0
    with LoopbackLLM(delay_s=delay, lifetime_s=life) as s:
        print(s.api_base, flush=True)
        time.sleep(life)
