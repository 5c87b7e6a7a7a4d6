"""`TranscribedLM`: a `dspy.LM` that checks each call's temperature and records each call.

It hooks `__call__`/`acall` — the public entry points, which DSPy 3.4 keeps — and runs DSPy's own
prepare/execute/finalize steps in between, so DSPy's cache, retries, history, usage tracking and
callbacks behave exactly as for a plain `dspy.LM` (it does not override the deprecated
`forward`/`aforward`). What it adds, per call: a transcript line (when a writer is attached), the
counts of every active `UsageMeter`, and the request key `lm=replay` answers by.
"""

from __future__ import annotations

import asyncio
import datetime
import time
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any

import dspy
from dspy.clients._deprecation import warn_openai_messages
from dspy.clients.backend_selection import CLIENT_KEYS
from dspy.utils.callback import with_callbacks

from ip_runtime.errors import OutputError
from ip_runtime.lm.errors import TemperatureError
from ip_runtime.lm.transcripts import SCHEMA_VERSION, TranscriptWriter, current_scope, request_key, scrub


@dataclass
class CallContext:
    """The call in flight, visible to the engine it runs on (used by the replay engine)."""

    key: str
    messages: Any
    config: dict[str, Any]
    candidate: int = 0


_CALL: ContextVar[CallContext | None] = ContextVar("ip_lm_call", default=None)


def current_call() -> CallContext | None:
    return _CALL.get()


def _call_messages(call: Any) -> Any:
    if call.request is not None:
        from dspy.clients.lm15_boundary import history_messages

        return history_messages(call.request)
    return call.legacy.get("messages")


def _call_config(call: Any) -> dict[str, Any]:
    """What the caller asked for on this call (not the LM's defaults), without connection settings."""
    if call.request is not None:
        from dspy._vendor.lm15.serde import request_to_dict

        body = request_to_dict(call.request)
        return {k: v for k, v in body.items() if k not in ("model", "messages", "system")}
    return {k: v for k, v in call.kwargs.items() if k not in CLIENT_KEYS and k != "cache"}


def _finish_reason(result: Any) -> str | None:
    try:
        if result.responses:
            return result.responses[0].finish_reason
        from dspy.clients.legacy_outputs import value

        choices = value(result.raw, "choices", None) or []
        return value(choices[0], "finish_reason", None) if choices else None
    except Exception:  # advisory field: never fail a completed call over it
        return None


class TranscribedLM(dspy.LM):
    """A `dspy.LM` (any engine) with transcripts, usage meters and a temperature range.

    Args beyond `dspy.LM`'s:
        transcript: a `TranscriptWriter` (or None: no file, meters still count).
        temperature_range: (low, high) the provider accepts; a call outside is a `TemperatureError`.
        lm_name: the config name (embedded, openai, ...) written on every transcript line.
    """

    def __init__(
        self,
        model: str,
        *,
        transcript: TranscriptWriter | None = None,
        temperature_range: tuple[float, float] = (0.0, 2.0),
        lm_name: str | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(model, **kwargs)
        self.transcript = transcript
        self.temperature_range = (float(temperature_range[0]), float(temperature_range[1]))
        self.lm_name = lm_name or model
        self._capabilities: dict[str, Any] | None = None
        self.check_temperature(self.kwargs.get("temperature"))

    def check_temperature(self, temperature: Any) -> None:
        if temperature is None:
            return
        low, high = self.temperature_range
        if isinstance(temperature, bool) or not isinstance(temperature, (int, float)):
            raise TemperatureError(f"temperature must be a number, got {temperature!r}")
        if not low <= temperature <= high:
            raise TemperatureError(
                f"temperature {temperature} is outside [{low:g}, {high:g}], the range {self.lm_name} "
                f"({self.model}) accepts; cap the schedule at {high:g} (values are never clamped silently)"
            )

    def capabilities(self) -> dict[str, Any]:
        """What adapters were told about this LM (recorded so that replay can tell them the same)."""
        if self._capabilities is None:
            try:
                self._capabilities = {"response_schema": bool(self.supports_response_schema),
                                      "params": sorted(self.supported_params)}
            except Exception:
                self._capabilities = {}
        return self._capabilities

    # --- entry points --------------------------------------------------------------------------

    @with_callbacks
    def __call__(self, prompt: Any = None, *, messages: Any = None, **kwargs: Any) -> Any:
        from dspy.clients.execution import execute, finalize, prepare

        self.check_temperature(kwargs.get("temperature", self.kwargs.get("temperature")))
        call = prepare(self, prompt, messages, kwargs)
        warn_openai_messages(self, messages)
        context = self._context(call)
        token = _CALL.set(context)
        start = time.perf_counter()
        try:
            result = execute(self, call)
        except BaseException as exc:
            self._record(context, call, None, time.perf_counter() - start, exc)
            raise
        finally:
            _CALL.reset(token)
        latency = time.perf_counter() - start
        outputs = finalize(self, call, result)
        self._record(context, call, result, latency, None)
        return outputs

    @with_callbacks
    async def acall(self, prompt: Any = None, *, messages: Any = None, **kwargs: Any) -> Any:
        from dspy.clients.execution import aexecute, finalize, prepare

        self.check_temperature(kwargs.get("temperature", self.kwargs.get("temperature")))
        call = await asyncio.to_thread(prepare, self, prompt, messages, kwargs, asynchronous=True)
        warn_openai_messages(self, messages)
        context = self._context(call)
        token = _CALL.set(context)
        start = time.perf_counter()
        try:
            result = await aexecute(self, call)
        except BaseException as exc:
            self._record(context, call, None, time.perf_counter() - start, exc)
            raise
        finally:
            _CALL.reset(token)
        latency = time.perf_counter() - start
        outputs = finalize(self, call, result)
        self._record(context, call, result, latency, None)
        return outputs

    # --- recording -----------------------------------------------------------------------------

    def _context(self, call: Any) -> CallContext:
        messages = scrub(_call_messages(call))
        config = scrub(_call_config(call))
        return CallContext(request_key(messages, config), messages, config)

    def _record(self, context: CallContext, call: Any, result: Any, latency: float,
                error: BaseException | None) -> None:
        scope = current_scope()
        usage = dict(result.usage or {}) if result is not None else {}
        details = usage.get("prompt_tokens_details") or {}
        prompt_tokens = int(usage.get("prompt_tokens") or 0)
        completion_tokens = int(usage.get("completion_tokens") or 0)
        cached = int(details.get("cached_tokens") or 0) if isinstance(details, dict) else 0
        cache_hit = bool(result is not None and result.cache_hit)
        for meter in scope.meters:
            meter.add(prompt_tokens=prompt_tokens, completion_tokens=completion_tokens,
                      cached_prompt_tokens=cached, cache_hit=cache_hit, error=error is not None, latency_s=latency)
        if self.transcript is None:
            return
        defaults = {k: v for k, v in self.kwargs.items() if k not in CLIENT_KEYS and v is not None}
        merged = {**defaults, **context.config}
        record: dict[str, Any] = {
            "v": SCHEMA_VERSION,
            "ts": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="milliseconds"),
            "lm": self.lm_name,
            "model": self.model,
            "request_key": context.key,
            "tags": dict(scope.tags),
            "temperature": merged.get("temperature"),
            "messages": context.messages,
            "config": context.config,
            "lm_defaults": defaults,
            "capabilities": self.capabilities(),
        }
        if result is not None:
            outputs = list(result.outputs or [])
            first = outputs[0] if outputs else None
            record.update({
                "response": first.get("text") if isinstance(first, dict) else first,
                "outputs": outputs if len(outputs) != 1 or isinstance(first, dict) else None,
                "finish_reason": _finish_reason(result),
                "prompt_tokens": prompt_tokens,
                "completion_tokens": completion_tokens,
                "cached_prompt_tokens": cached,
                "cache_hit": cache_hit,
            })
        else:
            record.update({"response": None, "cache_hit": False,
                           "error": {"type": type(error).__name__, "message": str(error)[:2000]}})
        record["latency_s"] = round(latency, 6)
        try:
            self.transcript.write(record)
        except OutputError:  # a full disk stops the run (exit 2): a record without its transcript is half a result
            raise
        except Exception:  # anything else must not turn a good answer into a failed episode
            import logging

            logging.getLogger(__name__).exception("could not write transcript line to %s", self.transcript)
