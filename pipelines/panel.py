"""A critic panel: several validator chains judge one step and their verdicts are combined.

LLM-Modulo (Kambhampati et al. 2024) surrounds the planner with a bank of critics, hard (sound, e.g. a
rule-based precondition check) and soft (a model's self-critique), and back-prompts the planner with what
they say. Here each critic is a validator chain of the method (`steps` is the critic ``steps``, further
ones are listed under ``critics:``); every critic judges the step, and ``combine`` decides:

- ``any_reject``: the step is rejected if one critic rejects it (a hard critic vetoes);
- ``majority``: accepted when more critics accept than reject; a tie rejects.

A critic that gives no verdict (a step accepted unchecked) neither accepts nor rejects. The feedback is
every rejecting critic's, each under its name, so the re-planner hears all of them.
"""

from __future__ import annotations

from typing import Any

__all__ = ["combine"]


def combine(verdicts: list[dict[str, Any]], how: str) -> tuple[bool, str]:
    """(accepted, combined feedback) of the critics' `verdicts` ({critic, verdict, feedback, ...} each)."""
    accepts = sum(1 for v in verdicts if v["verdict"] is True)
    rejects = [v for v in verdicts if v["verdict"] is False]
    ok = not rejects if how == "any_reject" else accepts > len(rejects)
    if ok:
        return True, ""
    lines = [f"[{v['critic']}] {v['feedback'] or 'rejects the step.'}" for v in rejects]
    if not lines:  # majority with no verdict on either side
        lines = ["No critic accepted the step."]
    head = "" if how == "any_reject" else f"{len(rejects)} of {len(verdicts)} critics reject the step. "
    return False, head + " ".join(lines)
