"""Episode records: one JSON line per episode in a run's ``episodes.jsonl``.

The record is the contract between the runner, the report and anyone reading results: the simulator's
verdict (`success`) is the ground truth; `validator_accepted` is what the method's validator concluded.
Per validated step, the validator's verdict sits beside the simulator's truth, so false accepts and false
rejects can be counted.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Iterator

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["StepRecord", "EpisodeRecord", "append_jsonl", "read_jsonl", "episode_key", "RECORD_VERSION"]

RECORD_VERSION = 1


class StepRecord(BaseModel):
    """One validated step of one planning attempt."""

    model_config = ConfigDict(extra="forbid")

    attempt: int  # 1-based planning pass this step belongs to
    index: int  # 0-based position in the plan
    action: str  # "(pickup b1)" as the model wrote it (canonicalised where it parsed)
    claimed_state: list[str] | None = None  # the state the model says the action reaches
    verdict: bool | None = None  # the validator's verdict: True feasible, False infeasible, None no validator
    feedback: str = ""
    # the simulator's truth, from the state the plan really reaches before this step
    applicable: bool | None = None  # None when the action does not parse/ground
    claimed_state_correct: bool | None = None
    true_state: list[str] | None = None
    unsatisfied: list[str] = Field(default_factory=list)
    parse_error: str = ""
    inverse_action: str | None = None  # inverse prompting: what the model wrote
    inverted_state: list[str] | None = None
    difference: list[str] | None = None
    validator_state: list[str] | None = None  # the state the validator says the action reaches
    validator_state_correct: bool | None = None  # the validator's view of the claimed state
    reason: str | None = None  # the validator's one-line reason


class EpisodeRecord(BaseModel):
    model_config = ConfigDict(extra="forbid")

    record_version: int = RECORD_VERSION
    domain: str
    domain_version: int = 0  # domain.yaml's `version`: bumped by any change that can change scores
    n: int
    problem_id: str  # "p01"
    seed: int
    method: str
    model: str
    success: bool  # the simulator's verdict on the final plan
    validator_accepted: bool | None  # the validator's final verdict; None for a method without one
    attempts: int  # planning passes: 1 + refinements
    plan: list[str]
    steps: list[StepRecord] = Field(default_factory=list)
    goal_check: bool | None = None  # the validator's goal verdict on the final plan, where it has one
    translation_ok: bool | None = None  # translated (s0, goal) equal the problem's (None: not translated)
    execution_replans: int = 0
    lm_calls: int = 0  # calls the steps made: answered, failed or from the cache (a repair re-ask is one)
    lm_requests: int = 0  # requests sent to the model, every retry included (cache hits send none)
    lm_failed_requests: int = 0  # requests that got no answer (timeout, HTTP error, refused connection)
    prompt_tokens: int = 0
    completion_tokens: int = 0
    wall_s: float = 0.0
    error: str | None = None
    domain_file: str = ""
    problem_file: str = ""
    reference_plan_length: int | None = None
    config_hash: str = ""
    translation: dict | None = None  # the model's translation: init, goal, attempts
    key: str = ""  # episode_key(...) of this record


def episode_key(domain: str, n: int, problem_id: str, method: str, model: str, seed: int) -> str:
    """The identity of an episode inside a run: used to skip finished episodes on resume."""
    return f"{domain}/n{n}/{problem_id}/{method}/{model}/s{seed}"


def append_jsonl(path: str | Path, obj: BaseModel | dict) -> None:
    """Append one whole line with a single write, then flush and fsync: a kill never leaves half a
    record before a complete one (a torn last line is skipped by `read_jsonl`)."""
    data = obj.model_dump_json() if isinstance(obj, BaseModel) else json.dumps(obj, sort_keys=True)
    line = (data + "\n").encode("utf-8")
    fd = os.open(str(path), os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        # a torn line from an earlier kill would glue onto ours: start on a fresh line if needed
        size = os.fstat(fd).st_size
        if size:
            with open(path, "rb") as fh:
                fh.seek(size - 1)
                if fh.read(1) != b"\n":
                    line = b"\n" + line
        os.write(fd, line)
        os.fsync(fd)
    finally:
        os.close(fd)


def read_jsonl(path: str | Path) -> Iterator[dict]:
    """The complete JSON lines of a file; a torn or corrupt line is skipped."""
    p = Path(path)
    if not p.exists():
        return
    with p.open("rb") as fh:
        for raw in fh:
            if not raw.endswith(b"\n"):
                break  # torn last line
            try:
                yield json.loads(raw)
            except json.JSONDecodeError:
                continue
