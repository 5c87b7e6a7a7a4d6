"""Run a method's step chain over one context.

The chain is the method's entries of one phase (validator steps, or goal steps), in order. Each entry reads
its inputs from the context (under its bindings) and writes its outputs back, under their plain names and
under ``<alias>.<field>``. Model steps are the program's `TypedStep` sub-modules; computed steps call their
registered function. When a step writes ``feasible = False`` and a later step would write a verdict too,
the chain stops there: the earlier step is a screen (e.g. a standard check before the inverse steps).

A model step listed with ``votes: n`` (``- verify_state: {votes: 5}``) is asked n times, each a sample of
its own (`pipelines.steps.sample_config`: another ``rollout_id`` and seed, at the method's
``vote_temperature`` or the schedule's, whichever is higher: at temperature 0 the n answers would be one).
The step's decision (``feasible``, ``goal_reached`` or ``state_correct``, the first it writes; else its
whole answer) is the value most votes give; a tie rejects (the decision is False; a step without a
decision fails, as an unreadable answer does). The answer written on is the first vote that gave the
winning value; every vote is kept in ``ctx.votes[alias]`` for the step record.
"""

from __future__ import annotations

import json
from collections import Counter
from typing import Any, Callable

from ip_runtime.lm import transcript_context
from pipelines.config import StepEntry
from pipelines.contract import Context
from pipelines.steps import StepFailure

__all__ = ["run_chain", "normalise", "DECISIONS", "majority"]

DECISIONS = ("feasible", "goal_reached", "state_correct")  # what a vote decides, in order of precedence


def normalise(value: Any) -> Any:
    """Lists of atoms as sorted sets, booleans as bool: answers compare and record the same way."""
    if isinstance(value, bool):
        return value
    if isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        return sorted(set(value))
    return value


def majority(values: list[Any]) -> tuple[Any, bool]:
    """(the value strictly most frequent in `values`, False), or (None, True) on a tie for the top."""
    counts = Counter(json.dumps(v, sort_keys=True, default=str) for v in values)
    ranked = counts.most_common()
    if not ranked or (len(ranked) > 1 and ranked[0][1] == ranked[1][1]):
        return None, True
    return json.loads(ranked[0][0]), False


def _vote(e: StepEntry, step: Any, inputs: dict[str, Any], ctx: Context, *, vocab: Any, temperature: float,
          vote_temperature: float) -> dict[str, Any]:
    outputs_of = e.spec.outputs
    decision = next((d for d in DECISIONS if d in outputs_of), None)
    t = max(temperature, vote_temperature)
    votes: list[dict[str, Any]] = []
    for i in range(e.votes):
        with transcript_context(vote=i + 1):
            try:
                pred = step(vocab=vocab, temperature=t, sample=i, **inputs)
            except StepFailure as exc:  # an unreadable vote abstains
                votes.append({"vote": i + 1, "error": exc.reason})
                continue
        votes.append({"vote": i + 1, "answer": {f: normalise(getattr(pred, f)) for f in outputs_of}})
    answers = [v["answer"] for v in votes if "answer" in v]
    record: dict[str, Any] = {"n": e.votes, "temperature": t, "decides": decision or "answer", "votes": votes}
    ctx.votes[e.alias] = record
    if not answers:
        raise StepFailure(e.alias, f"none of its {e.votes} votes could be read ({votes[-1]['error']})")
    keyed = [a[decision] if decision else a for a in answers]
    winner, tie = majority(keyed)
    record.update(result=winner, tie=tie, counts=dict(Counter(json.dumps(k, sort_keys=True) for k in keyed)))
    if tie:
        if decision is None:
            raise StepFailure(e.alias, f"its {len(answers)} votes tie")
        rejected = next((a for a in answers if a[decision] is False), answers[0])
        record["result"] = False
        return {**rejected, decision: False}
    return next(a for a, k in zip(answers, keyed) if k == winner)


def run_chain(entries: list[StepEntry], ctx: Context, module: Callable[[str], Any], *, vocab: Any,
              temperature: float, vote_temperature: float = 0.0) -> Context:
    """Run `entries` over `ctx` (in place); `module(alias)` is the model step's module. Raises StepFailure."""
    verdict = "feasible" if entries and entries[0].spec.phase == "step" else "goal_reached"
    last = max((i for i, e in enumerate(entries) if verdict in e.spec.outputs), default=-1)
    for i, e in enumerate(entries):
        spec = e.spec
        inputs = {f: ctx.get(e.source_of(f)) for f in spec.inputs}
        for f in spec.optional:
            if e.source_of(f) in ctx:
                inputs[f] = ctx.get(e.source_of(f))
        if spec.signature is not None and e.votes > 1:
            outputs = _vote(e, module(e.alias), inputs, ctx, vocab=vocab, temperature=temperature,
                            vote_temperature=vote_temperature)
        elif spec.signature is not None:
            pred = module(e.alias)(vocab=vocab, temperature=temperature, **inputs)
            outputs = {f: normalise(getattr(pred, f)) for f in spec.outputs}
        else:
            outputs = spec.fn(inputs)
        ctx.write(e.alias, outputs)
        if i < last and outputs.get(verdict) is False:
            break
    return ctx
