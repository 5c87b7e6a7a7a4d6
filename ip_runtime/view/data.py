"""What the run viewer shows, gathered from run directories: pure data, no HTML.

For every episode (deduplicated by key as `ip_runtime.report.tables` does) the viewer needs a small index row
(the Episodes table), a detail object (opened on demand: task text, translation against the true problem,
attempts, the final plan on the simulator, the calls' headlines) and the calls themselves (requests and
answers from `transcripts.jsonl`, opened on demand). The calls are tied to the steps they served by
`align_calls`: transcripts carry the episode key and the step name, the records the order of steps.
"""

from __future__ import annotations

import json
import logging
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Sequence

from ip_runtime.lm.transcripts import secret_values, scrub
from ip_runtime.records.episode import read_jsonl
from ip_runtime.report.tables import load_record_set
from ip_runtime.view.episode import EpisodeData, align_by_tags, tagged
from ip_runtime.view.verify import verification_episodes

__all__ = ["EpisodeData", "ViewData", "collect", "attach_calls", "by_run", "align_calls", "PLANNER_STEPS"]

log = logging.getLogger(__name__)

TRANSCRIPTS_FILE = "transcripts.jsonl"
PLANNER_STEPS = frozenset({"plan_next", "replan_next", "plan_whole", "replan_whole"})
WHOLE_PLANNERS = frozenset({"plan_whole", "replan_whole"})
ERROR_CHARS = 300  # the index row's error text; the episode shows all of it


@dataclass
class ViewData:
    episodes: list[EpisodeData]
    run_dirs: list[Path]
    sources: list[str]
    invalid: int = 0
    duplicates: int = 0
    superseded: int = 0  # records a rerun's retry replaced: hidden (the file keeps them)
    calls_loaded: bool = True  # False: `attach_calls` reads them run by run (what `write_view` does)


def collect(run_dirs: Sequence[str | Path], calls: bool = True) -> ViewData:
    """Every episode under the run or sweep directories, with its calls (`calls=False`: without them, for
    `attach_calls` to read one run at a time: a sweep's transcripts can be far bigger than memory should
    hold). Bad input is an `InputError`."""

    found = _episode_records(run_dirs)  # the report's records: the same episodes, deduplicated the same way
    episodes = [EpisodeData(k, rec, path.parent) for k, (rec, path) in enumerate(zip(found.records, found.files))]
    verified, _ = verification_episodes(run_dirs, len(episodes))  # ip-verify's plans, shown as episodes
    if not episodes and not verified:
        load_record_set(run_dirs)  # raises: no episode records (the report's message)
    episodes += verified
    dirs = list(dict.fromkeys([*(path.parent for path in found.files), *(ep.run_dir for ep in verified)]))
    if calls:
        for eps in by_run(episodes).values():
            attach_calls(eps)
    return ViewData(episodes, dirs, [str(d) for d in run_dirs], found.invalid, found.duplicates, found.superseded,
                    calls_loaded=calls)


def _episode_records(run_dirs: Sequence[str | Path]) -> Any:
    """`load_record_set` over the directories that hold episodes (ip-verify's hold verifications only)."""
    from ip_runtime.records.episode import RecordSet
    from ip_runtime.report.verify import find_verification_files

    with_episodes = [d for d in run_dirs if not Path(d).is_dir() or any(Path(d).rglob("episodes.jsonl"))
                     or not find_verification_files([d])]
    return load_record_set(with_episodes) if with_episodes else RecordSet()


def by_run(episodes: Sequence[EpisodeData]) -> dict[Path, list[EpisodeData]]:
    """The episodes grouped by run directory, in order."""
    out: dict[Path, list[EpisodeData]] = defaultdict(list)
    for ep in episodes:
        out[ep.run_dir].append(ep)
    return out


def attach_calls(episodes: Sequence[EpisodeData]) -> None:
    """Read the calls of these episodes (of one run directory) from its transcripts.jsonl, in order: those of
    the record shown (a retried episode's calls carry the tag `retry`; those of superseded records are left
    out)."""
    if not episodes:
        return
    eps = {ep.key: ep for ep in episodes}
    for ep in episodes:
        ep.calls = []
    for line in _transcript_lines(episodes[0].run_dir / TRANSCRIPTS_FILE):
        tags = line.get("tags") or {}
        ep = eps.get(str(tags.get("episode", "")))
        if ep is not None and tags.get("retry", 0) == ep.record.retry:
            ep.calls.append(line)


def _transcript_lines(path: Path) -> Iterator[dict[str, Any]]:
    """Transcript lines, scrubbed again (credential-like keys, secret environment values): a transcript
    never holds them, and a page must not be the place where one would leak."""
    secrets = secret_values()
    for obj in read_jsonl(path):
        if not isinstance(obj, dict):
            continue
        if secrets:
            text = json.dumps(obj, ensure_ascii=False)
            if any(s in text for s in secrets):
                for s in secrets:
                    text = text.replace(s, "***")
                obj = json.loads(text)
        yield scrub(obj)


def _answer(call: dict[str, Any]) -> dict[str, Any] | None:
    text = call.get("response")
    if not isinstance(text, str):
        return None
    try:
        out = json.loads(text)
    except json.JSONDecodeError:
        return None
    return out if isinstance(out, dict) else None


def _ends_attempt(step: Any) -> bool:
    """A rejected step, or one that could not be read or grounded, ends its planning pass."""
    return step.verdict is False or (step.verdict is None and bool(step.parse_error))


def align_calls(steps: Sequence[Any], calls: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Which step record (index into `steps`) and which attempt each call served.

    Returns one dict per call: ``{"phase": "translate"|"plan"|"validate"|"goal"|"other", "attempt": int | None,
    "step": int | None}``. The loop's order makes this a walk: a step-wise planner call opens a plan step,
    a whole-plan planner call opens an attempt and each repetition of the first validator step after it
    opens the next step; a planner answer ``(done)`` and a goal check belong to the attempt, not to a step;
    a new attempt starts with the first planner call after a goal check or a step that ended its pass.
    The records' own `attempt` numbers win where they are known. Calls tagged with their attempt and step
    index (the program tags them) are looked up instead (`ip_runtime.view.episode.align_by_tags`).
    """
    if tagged(calls):
        return align_by_tags(steps, calls)
    out: list[dict[str, Any]] = []
    j = -1  # the step record the current calls serve
    attempt = 0
    new_attempt = True
    whole = False
    first_validator: str | None = None

    def take_next() -> int | None:
        nonlocal j, attempt, new_attempt
        j += 1
        if j >= len(steps):
            return None
        attempt = steps[j].attempt or attempt
        if _ends_attempt(steps[j]):
            new_attempt = True
        return j

    for call in calls:
        name = str((call.get("tags") or {}).get("step", ""))
        if name == "translate":
            out.append({"phase": "translate", "attempt": None, "step": None})
        elif name in PLANNER_STEPS:
            whole = name in WHOLE_PLANNERS
            if new_attempt or whole:
                attempt += 1
                new_attempt = False
            first_validator = None
            action = str((_answer(call) or {}).get("action", "")).strip().lower()
            if whole or action == "(done)":
                out.append({"phase": "plan", "attempt": attempt, "step": None})
            else:
                out.append({"phase": "plan", "attempt": attempt, "step": take_next()})
                out[-1]["attempt"] = attempt
        elif name == "check_goal":
            out.append({"phase": "goal", "attempt": attempt or None, "step": None})
            new_attempt = True
        elif not name:
            out.append({"phase": "other", "attempt": None, "step": None})
        else:  # a validator step
            index: int | None = j if 0 <= j < len(steps) else None
            if whole and (first_validator is None or name == first_validator):
                first_validator = first_validator or name
                index = take_next()
            out.append({"phase": "validate", "attempt": attempt or None, "step": index})
    return out
