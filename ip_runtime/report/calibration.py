"""The validator judged where its inputs are the truth: per-step confusion on the steps whose state before is
the state the simulator reaches.

The per-step confusion of `report.tables` counts every judged step. After a validator lets a wrong step
through, the steps after it are planned and judged from a state that is not the world's: a validator that
judges them right for the state it was told still counts as wrong against the simulator (and a step after an
inapplicable one has no truth at all: the simulator stops there). So its false-accept rate mixes the
validator's own error with the cascade of an earlier one. This table counts only the steps judged from the
true state: the translation was right (or not asked), and every earlier step of the same planning attempt was
applicable with its claimed state right (an attempt that starts after a kept prefix, ``replan_from: prefix``,
is left out from its first step). On these, a false accept or a false reject is the validator's own, which is
what a model of known fallibility (`lm=synthetic`) lets one check against its configured rates.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Iterable, Sequence

from ip_runtime.records.episode import EpisodeRecord, StepRecord
from ip_runtime.report.tables import StepConfusion, order_methods, step_confusion_of

__all__ = ["true_state_steps", "true_state_confusion", "render_true_state_confusion"]


def true_state_steps(rec: EpisodeRecord) -> list[StepRecord]:
    """The steps of `rec` planned and judged from the true state (module docstring), in record order."""
    if rec.translation_ok is False:
        return []
    out: list[StepRecord] = []
    clean: dict[int, int] = {}  # attempt -> the index the next true-state step of that attempt has
    for s in rec.steps:
        expected = clean.get(s.attempt, 0)
        if s.index != expected:
            clean[s.attempt] = -1  # a gap or a step after a wrong one: no more true-state steps in this attempt
            continue
        out.append(s)
        clean[s.attempt] = s.index + 1 if (s.applicable is True and s.claimed_state_correct is True) else -1
    return out


def true_state_confusion(records: Sequence[EpisodeRecord]) -> list[StepConfusion]:
    """Per model × method, the confusion of the verdicts on the true-state steps (`StepConfusion`, domain None)."""
    cells: dict[tuple[str, str], list[StepRecord]] = defaultdict(list)
    for r in records:
        if r.not_run:
            continue
        cells[(r.model, r.method)].extend(true_state_steps(r))
    out = []
    for model in sorted({m for m, _ in cells}):
        for method in order_methods(me for mo, me in cells if mo == model):
            out.append(_confusion(model, method, cells[(model, method)]))
    return out


def _confusion(model: str, method: str, steps: Iterable[StepRecord]) -> StepConfusion:
    return step_confusion_of(model, method, None, steps)


def render_true_state_confusion(rows: Sequence[StepConfusion], model: str, fmt, label) -> list[str]:
    """The Markdown section for `model` (`fmt`: the report's rate format, `label`: its method names)."""
    mine = [s for s in rows if s.model == model and s.steps]
    if not mine:
        return []
    out = [f"## Validator per step, judged from the true state — {model}", "",
           "| method | steps judged | truly infeasible | false accepts | inapplicable accepted | truly feasible | "
           "false rejects |", "|---|---|---|---|---|---|---|"]
    for s in mine:
        out.append(f"| {label(s.method)} | {s.steps} | {s.truly_bad} | {fmt(s.false_accept_rate, 1, counts=True)} | "
                   f"{fmt(s.inapplicable_accept_rate, 1, counts=True)} | {s.truly_ok} | "
                   f"{fmt(s.false_reject_rate, 1, counts=True)} |")
    out += ["", "Only the steps whose state before is the simulator's: the translation right and every earlier "
            "step of the attempt applicable with its claimed state right (`ip_runtime.report.calibration`). "
            "Here a false accept or reject is the validator's own, not the cascade of an earlier one.", ""]
    return out
