"""The episode view's content beyond the planning attempts: calls tied to steps by their tags, execution.

Since the program tags every LM call of a planning pass with its ``attempt`` (1-based, as the records
count) and every call of a plan step with its ``step_index`` (0-based, as `StepRecord.index`), a call's
step is looked up, not inferred from the order of the loop (`align_calls` keeps that walk for transcripts
written before the tags). The execution timeline's frames are paths relative to the run directory; the
page turns them into paths relative to itself (`run_hrefs`), so it opens from disk wherever it was written.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence
from urllib.parse import quote

from ip_runtime.records.episode import EpisodeRecord, episode_key

__all__ = ["EpisodeData", "tagged", "align_by_tags", "run_href"]

_PLANNERS = frozenset({"plan_next", "replan_next", "plan_whole", "replan_whole"})


def _tags(call: dict[str, Any]) -> dict[str, Any]:
    tags = call.get("tags")
    return tags if isinstance(tags, dict) else {}


def tagged(calls: Sequence[dict[str, Any]]) -> bool:
    """Every call outside the translation names its attempt (transcripts written since the tags exist)."""
    return bool(calls) and all(_tags(c).get("step") == "translate" or isinstance(_tags(c).get("attempt"), int)
                               for c in calls)


def align_by_tags(steps: Sequence[Any], calls: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """`align_calls`'s answer read from the tags: per call its phase, attempt and step record (or None)."""
    where = {(s.attempt, s.index): j for j, s in enumerate(steps)}
    out = []
    for call in calls:
        t = _tags(call)
        name = str(t.get("step", ""))
        attempt, index = t.get("attempt"), t.get("step_index")
        if name == "translate":
            out.append({"phase": "translate", "attempt": None, "step": None, "exact": True})
            continue
        phase = "plan" if name in _PLANNERS else "goal" if name in ("check_goal", "check_goal_rules") else "validate"
        j = where.get((attempt, index)) if isinstance(index, int) else None
        out.append({"phase": phase, "attempt": attempt, "step": j, "exact": True})
    return out


def run_href(run_dir: Path, out: Path) -> str:
    """The run directory as a URL path relative to the page's folder ("" when they are the same)."""
    try:
        rel = os.path.relpath(Path(run_dir).resolve(), Path(out).resolve())
    except ValueError:  # another drive: an absolute file URL
        return Path(run_dir).resolve().as_uri() + "/"
    rel = Path(rel).as_posix()
    return "" if rel == "." else quote(rel) + "/"


@dataclass
class EpisodeData:
    """One episode: its record, where it came from, and its calls (transcript lines, in order)."""

    index: int
    record: EpisodeRecord
    run_dir: Path
    calls: list[dict[str, Any]] = field(default_factory=list)
    verification: Any = None  # a plan judged by ip-verify (its VerificationRecord), shown as one attempt

    @property
    def kind(self) -> str:
        return "episode" if self.verification is None else "verification"

    @property
    def key(self) -> str:
        return self.record.key or episode_key(self.record.domain, self.record.n, self.record.problem_id,
                                              self.record.method, self.record.model, self.record.seed)
