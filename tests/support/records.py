"""Episode records for the job engine, runner, record-reader, report, viewer and command tests: `_rec` (an InversePrompt
record with the success, error, retry and calls given, keyed as the runner keys it), `record` (a plain no_validator
one), `keys` (the keys of an episodes.jsonl, in order) and `_records` (a run's records, each validated)."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.records.episode import (
    EpisodeRecord,  # noqa: E402
    read_jsonl,
)


def _rec(pid: str, success: bool = False, error: str | None = None, retry: int = 0, calls: int = 4,
         accepted: bool | None = True) -> EpisodeRecord:
    return EpisodeRecord(domain="blocksworld", n=3, problem_id=pid, seed=0, method="inverse_prompt", model="m",
                         success=success, validator_accepted=accepted, attempts=2, plan=[], lm_calls=calls,
                         prompt_tokens=10 * calls, completion_tokens=calls, wall_s=1.0, error=error, retry=retry,
                         key=f"blocksworld/n3/{pid}/inverse_prompt/m/s0")

def keys(path: Path) -> list[str]:
    return [r["key"] for r in read_jsonl(path)]

def record(problem_id: str = "p01", **kw) -> EpisodeRecord:
    base = dict(domain="blocksworld", n=3, problem_id=problem_id, seed=0, method="no_validator", model="m",
                success=True, validator_accepted=None, attempts=1, plan=["(pickup b1)"], key=f"k/{problem_id}")
    return EpisodeRecord(**{**base, **kw})

def _records(run_dir: Path) -> list[dict]:
    recs = list(read_jsonl(run_dir / "episodes.jsonl"))
    for r in recs:
        EpisodeRecord.model_validate(r)
    return recs
