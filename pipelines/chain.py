"""Run a method's step chain over one context.

The chain is the method's entries of one phase (validator steps, or goal steps), in order. Each entry reads
its inputs from the context (under its bindings) and writes its outputs back, under their plain names and
under ``<alias>.<field>``. Model steps are the program's `TypedStep` sub-modules; computed steps call their
registered function. When a step writes ``feasible = False`` and a later step would write a verdict too,
the chain stops there: the earlier step is a screen (e.g. a standard check before the inverse steps).
"""

from __future__ import annotations

from typing import Any, Callable

from pipelines.config import StepEntry
from pipelines.contract import Context

__all__ = ["run_chain", "normalise"]


def normalise(value: Any) -> Any:
    """Lists of atoms as sorted sets, booleans as bool: answers compare and record the same way."""
    if isinstance(value, bool):
        return value
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return sorted(set(value))
    return value


def run_chain(entries: list[StepEntry], ctx: Context, module: Callable[[str], Any], *, vocab: Any,
              temperature: float) -> Context:
    """Run `entries` over `ctx` (in place); `module(alias)` is the model step's module. Raises StepFailure."""
    verdict = "feasible" if entries and entries[0].spec.phase == "step" else "goal_reached"
    last = max((i for i, e in enumerate(entries) if verdict in e.spec.outputs), default=-1)
    for i, e in enumerate(entries):
        spec = e.spec
        inputs = {f: ctx.get(e.source_of(f)) for f in spec.inputs}
        for f in spec.optional:
            if e.source_of(f) in ctx:
                inputs[f] = ctx.get(e.source_of(f))
        if spec.signature is not None:
            pred = module(e.alias)(vocab=vocab, temperature=temperature, **inputs)
            outputs = {f: normalise(getattr(pred, f)) for f in spec.outputs}
        else:
            outputs = spec.fn(inputs)
        ctx.write(e.alias, outputs)
        if i < last and outputs.get(verdict) is False:
            break
    return ctx
