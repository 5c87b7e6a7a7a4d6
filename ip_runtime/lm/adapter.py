"""`TypedJSONAdapter`: DSPy's JSON adapter, plus an optional repair turn for an answer that does not parse.

With `lm.repair=1` an answer that cannot be read as the step's type (bad JSON, a missing field, a value
outside its pattern or Literal) is not yet a failed step: the adapter asks once more, quoting the parse
error after the model's own answer, and parses the reply. The re-ask is an LM call like any other: it is
counted (`lm_calls`, and `lm_repairs`), tagged ``repair`` in the transcript, and answered from the cache
or the recording like the first. If the reply does not parse either, the parse error is raised as before
and the step fails with it.

The setting lives on the LM (`TranscribedLM.repair`, from `lm.repair`), so one adapter serves every model;
a plain `dspy.LM` has none and gets no repair turn.
"""

from __future__ import annotations

import copy
import threading
import weakref
from typing import Any

import dspy
from dspy.clients._deprecation import adapter_message_call
from dspy.clients.capabilities import with_capability_planning
from dspy.utils.exceptions import AdapterParseError

from ip_runtime.lm.transcripts import transcript_context

__all__ = ["TypedJSONAdapter", "repair_message"]

_QUOTE = 400  # characters of the parse error quoted back to the model


def repair_message(signature: type[dspy.Signature], error: AdapterParseError) -> str:
    """The user turn that asks again, quoting why the previous answer could not be read."""
    reason = " ".join(str(getattr(error, "message", None) or error).split())
    if len(reason) > _QUOTE:
        reason = reason[:_QUOTE] + f"... ({len(reason)} characters)"
    fields = ", ".join(f"`{name}`" for name in signature.output_fields)
    return (f"Your answer above could not be read: {reason}\n\n"
            f"Answer again with only a JSON object with the fields {fields}, each value of the type the "
            "instructions give.")


_MISSING = object()
# the response format of each signature class, built once: DSPy builds a pydantic model and its JSON schema
# on every call (1-4 ms of CPU per call, on the critical path of a latency-bound job); the requests sent are
# byte for byte the same (tests/test_harness.py)
_FORMATS: "weakref.WeakKeyDictionary[type, dict[tuple, Any]]" = weakref.WeakKeyDictionary()
_FORMATS_LOCK = threading.Lock()


def _frozen(fmt: Any) -> Any:
    """A response format that hands out a fresh copy of its schema each time (DSPy's model returns one
    precomputed dict, which a caller may change in place: shared between calls, it must not be)."""
    if isinstance(fmt, type) and hasattr(fmt, "model_json_schema"):
        schema = fmt.model_json_schema()  # DSPy's precomputed schema: its override ignores the arguments
        fmt.model_json_schema = lambda *args, **kwargs: copy.deepcopy(schema)  # type: ignore[method-assign]
    return fmt


class TypedJSONAdapter(dspy.JSONAdapter):
    """`dspy.JSONAdapter` with `lm.repair` re-asks (0: none, the default), and each signature's response
    format built once."""

    def _prepare_response_format(self, lm: Any, lm_kwargs: dict[str, Any], signature: type[dspy.Signature]) -> None:
        # what DSPy's choice reads besides the signature: the LM's two capabilities and the adapter's flag
        key = (self.use_native_function_calling, "response_format" in (getattr(lm, "supported_params", ()) or ()),
               bool(getattr(lm, "supports_response_schema", False)))
        with _FORMATS_LOCK:
            fmt = _FORMATS.get(signature, {}).get(key, _MISSING)
        if fmt is _MISSING:
            scratch: dict[str, Any] = {}
            super()._prepare_response_format(lm, scratch, signature)
            fmt = _frozen(scratch.get("response_format", None))
            with _FORMATS_LOCK:
                _FORMATS.setdefault(signature, {})[key] = fmt
        if fmt is not None:
            lm_kwargs["response_format"] = copy.deepcopy(fmt) if isinstance(fmt, dict) else fmt

    @staticmethod
    def _repairs(lm: Any) -> int:
        value = getattr(lm, "repair", 0)
        return value if isinstance(value, int) and not isinstance(value, bool) and value > 0 else 0

    def _turns(self, lm: Any, lm_kwargs: dict[str, Any], signature: type[dspy.Signature], demos: list[dict[str, Any]],
               inputs: dict[str, Any]) -> tuple[type[dspy.Signature], list[dict[str, Any]]]:
        self._prepare_response_format(lm, lm_kwargs, signature)
        processed = self._call_preprocess(lm, lm_kwargs, signature, inputs)
        return processed, self.format(processed, demos, inputs)

    @staticmethod
    def _again(messages: list[dict[str, Any]], signature: type[dspy.Signature],
               error: AdapterParseError) -> list[dict[str, Any]]:
        answer = error.lm_response if isinstance(getattr(error, "lm_response", None), str) else ""
        return [*messages, {"role": "assistant", "content": answer},
                {"role": "user", "content": repair_message(signature, error)}]

    @with_capability_planning
    def __call__(self, lm: Any, lm_kwargs: dict[str, Any], signature: type[dspy.Signature],
                 demos: list[dict[str, Any]], inputs: dict[str, Any]) -> list[dict[str, Any]]:
        processed, messages = self._turns(lm, lm_kwargs, signature, demos, inputs)
        with adapter_message_call(lm, messages):
            outputs = lm(messages=messages, **lm_kwargs)
        for attempt in range(self._repairs(lm) + 1):
            try:
                return self._call_postprocess(processed, signature, outputs, lm, lm_kwargs)
            except AdapterParseError as exc:
                if attempt >= self._repairs(lm):
                    raise
                messages = self._again(messages, processed, exc)
                with transcript_context(repair=attempt + 1), adapter_message_call(lm, messages):
                    outputs = lm(messages=messages, **lm_kwargs)
        raise AssertionError("unreachable")  # pragma: no cover

    @with_capability_planning
    async def acall(self, lm: Any, lm_kwargs: dict[str, Any], signature: type[dspy.Signature],
                    demos: list[dict[str, Any]], inputs: dict[str, Any]) -> list[dict[str, Any]]:
        processed, messages = self._turns(lm, lm_kwargs, signature, demos, inputs)
        with adapter_message_call(lm, messages):
            outputs = await lm.acall(messages=messages, **lm_kwargs)
        for attempt in range(self._repairs(lm) + 1):
            try:
                return self._call_postprocess(processed, signature, outputs, lm, lm_kwargs)
            except AdapterParseError as exc:
                if attempt >= self._repairs(lm):
                    raise
                messages = self._again(messages, processed, exc)
                with transcript_context(repair=attempt + 1), adapter_message_call(lm, messages):
                    outputs = await lm.acall(messages=messages, **lm_kwargs)
        raise AssertionError("unreachable")  # pragma: no cover
