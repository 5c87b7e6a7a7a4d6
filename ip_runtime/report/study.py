"""The synthetic study's figure: success and LM calls of each method against the planner's error rate, one
panel per validator condition, from records of `lm=synthetic` models (`experiment=synthetic_study`).

A synthetic model's name carries its rates (`synthetic(translation=0,inapplicable=0.1,...)`). The planner's
error is the sum of its kinds (translation, inapplicable, detour, state) and the validator's condition is the
rest (false_accept, false_reject, inverse, difference); the figure draws one panel per validator condition,
planner error on x, a line per method: success (95 % Wilson interval) on top, LM calls per episode below. That
is where inverse prompting helps (a perfect validator: its line rises above no validator's as the planner
errs more), where false rejections only cost calls (success kept, calls up) and where false accepts erase the
gain (the line falls back toward no validator's). Pooled over the records' scenarios.
"""

from __future__ import annotations

import re
from pathlib import Path

from ip_runtime.report.tables import METHOD_LABELS, Rate, Report

__all__ = ["PLANNER_KINDS", "VALIDATOR_KINDS", "StudyPoint", "study_points", "plot_study", "render_study",
           "write_study", "STUDY_PNG"]

PLANNER_KINDS = ("translation", "inapplicable", "detour", "state")
VALIDATOR_KINDS = ("false_accept", "false_reject", "inverse", "difference")
STUDY_PNG = "synthetic_study.png"


def _rates(model: str) -> dict[str, float] | None:
    m = re.fullmatch(r"synthetic\((.*)\)", model)
    if not m:
        return None
    try:
        return {k: float(v) for k, v in (p.split("=", 1) for p in m.group(1).split(",") if "=" in p)}
    except ValueError:
        return None


class StudyPoint:
    """One method at one synthetic model: its planner error, validator condition, success and calls."""

    def __init__(self, model: str, method: str, planner: float, validator: tuple[tuple[str, float], ...],
                 success: Rate, calls_per_episode: float) -> None:
        self.model, self.method, self.planner, self.validator = model, method, planner, validator
        self.success, self.calls_per_episode = success, calls_per_episode


def condition_label(validator: tuple[tuple[str, float], ...]) -> str:
    parts = [f"{k.replace('_', ' ')} {v:g}" for k, v in validator if v]
    return "perfect validator" if not parts else ", ".join(parts)


def study_points(rep: Report) -> list[StudyPoint]:
    """The points of every synthetic model of `rep` (its average rows); [] when fewer than two models."""
    models = {m: r for m in rep.models if (r := _rates(m)) is not None}
    if len(models) < 2:
        return []
    cost = {(c.model, c.method): c for c in rep.cost}
    out = []
    for c in rep.success:
        if c.scenario is not None or c.model not in models or not c.success.n:
            continue
        r = models[c.model]
        planner = round(sum(r.get(k, 0.0) for k in PLANNER_KINDS), 6)
        validator = tuple((k, r.get(k, 0.0)) for k in VALIDATOR_KINDS)
        row = cost.get((c.model, c.method))
        calls = row.lm_calls / row.episodes if row and row.episodes else 0.0
        out.append(StudyPoint(c.model, c.method, planner, validator, c.success, calls))
    return out


def _conditions(points: list[StudyPoint]) -> list[tuple[tuple[str, float], ...]]:
    return sorted({p.validator for p in points}, key=lambda v: (sum(x for _, x in v), v))


def plot_study(points: list[StudyPoint], path: Path) -> Path:
    """The figure (module docstring), with the Agg canvas (no display, no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    conditions = _conditions(points)
    methods = [m for m in METHOD_LABELS if any(p.method == m for p in points)]
    methods += sorted({p.method for p in points} - set(methods))
    fig = Figure(figsize=(3.2 * len(conditions) + 1.8, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(conditions), squeeze=False, sharex=True)
    for j, cond in enumerate(conditions):
        top, bottom = axes[0][j], axes[1][j]
        for m in methods:
            pts = sorted((p for p in points if p.validator == cond and p.method == m), key=lambda p: p.planner)
            if not pts:
                continue
            xs = [p.planner for p in pts]
            ys = [p.success.value for p in pts]
            # Wilson's bounds can sit a rounding error beyond 0/n or n/n: no negative bar
            lo = [max(0.0, p.success.value - p.success.interval[0]) for p in pts]  # type: ignore[index, operator]
            hi = [max(0.0, p.success.interval[1] - p.success.value) for p in pts]  # type: ignore[index, operator]
            top.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, label=METHOD_LABELS.get(m, m))
            bottom.plot(xs, [p.calls_per_episode for p in pts], marker="o", label=METHOD_LABELS.get(m, m))
        top.set_title(condition_label(cond), fontsize="medium")
        top.set_ylim(-0.05, 1.05)
        bottom.set_xlabel("planner error (sum of its rates)")
        if j == 0:
            top.set_ylabel("success (95 % Wilson)")
            bottom.set_ylabel("LM calls per episode")
    axes[0][-1].legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle("lm=synthetic: success and calls against planner error, per validator condition")
    fig.savefig(path, dpi=110)
    return path


def render_study(points: list[StudyPoint], image: str | None = STUDY_PNG) -> list[str]:
    """The Markdown section: success per method at each (validator condition, planner error), and the figure."""
    if not points:
        return []
    methods = [m for m in METHOD_LABELS if any(p.method == m for p in points)]
    cell = {(p.validator, p.planner, p.method): p for p in points}
    out = ["## Synthetic study: success against planner error, per validator condition", "",
           "| validator | planner error | " + " | ".join(METHOD_LABELS[m] for m in methods) + " | calls per episode |",
           "|" + "---|" * (len(methods) + 3)]
    for cond in _conditions(points):
        for planner in sorted({p.planner for p in points if p.validator == cond}):
            succ = []
            for m in methods:
                p = cell.get((cond, planner, m))
                succ.append(f"{p.success.k}/{p.success.n}" if p else "—")
            calls = " / ".join(f"{cell[(cond, planner, m)].calls_per_episode:.0f}" for m in methods
                               if (cond, planner, m) in cell)
            out.append(f"| {condition_label(cond)} | {planner:g} | " + " | ".join(succ) + f" | {calls} |")
    out += ["", "Successes out of episodes, pooled over the scenarios; calls per episode in the methods' order. "
            "Each cell is one synthetic model (its rates in its name), never mixed with another model."]
    if image:
        out += ["", f"![synthetic study]({image})"]
    return out + [""]


def write_study(rep: Report, out: Path) -> dict[str, Path]:
    """synthetic_study.png when `rep` holds two or more synthetic models; {} otherwise."""
    points = study_points(rep)
    if not points:
        return {}
    return {STUDY_PNG: plot_study(points, out / STUDY_PNG)}
