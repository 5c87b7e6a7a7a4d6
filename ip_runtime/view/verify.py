"""Verified plans (`ip-verify`, verifications.jsonl) in the run viewer: each one is shown like an episode with
one attempt, whose steps are the episode page's step cards (the validator beside the simulator's truth),
and the overview gets the verification tables of `ip_runtime.report.verify`.

A verification record becomes an `EpisodeRecord` for the page (success = the simulator's `valid`,
validator_accepted = `accepted`, one attempt); what only a verification has (claims protocol, first invalid
and first rejected step, source line) travels beside it as `EpisodeData.extra`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

from ip_runtime.records.episode import EpisodeRecord
from ip_runtime.report.verify import (PLAN_HEADER, PLAN_NOTE, STEP_HEADER, STEP_NOTE, build_verify_report,
                                      find_verification_files, plan_row, step_row)
from ip_runtime.records.verification import VerificationRecord, read_verifications
from ip_runtime.view.episode import EpisodeData

__all__ = ["verification_episodes", "verification_tables", "as_episode_record", "verification_extra"]

def as_episode_record(r: VerificationRecord) -> EpisodeRecord:
    return EpisodeRecord(
        domain=r.domain, n=r.n, problem_id=r.id, seed=0, method=r.method, model=r.model, success=bool(r.valid),
        validator_accepted=r.accepted, attempts=1, plan=r.plan, steps=r.steps, goal_check=r.goal_check,
        lm_calls=r.lm_calls, lm_requests=r.lm_requests, lm_failed_requests=r.lm_failed_requests,
        prompt_tokens=r.prompt_tokens, completion_tokens=r.completion_tokens, reasoning_tokens=r.reasoning_tokens,
        wall_s=r.wall_s, error=r.error,
        domain_file=r.domain_file, problem_file=r.problem_file, config_hash=r.config_hash, key=r.key)


def verification_extra(r: VerificationRecord) -> dict[str, Any]:
    return {"id": r.id, "source": r.source, "claims": r.claims, "all_steps": r.all_steps, "valid": r.valid,
            "goal_reached": r.goal_reached, "accepted": r.accepted, "first_invalid_step": r.first_invalid_step,
            "first_rejected_step": r.first_rejected_step, "names": r.names, "task_text": r.task_text,
            "plan_length": len(r.plan)}


def verification_episodes(run_dirs: Sequence[str | Path], start: int) -> tuple[list[Any], list[VerificationRecord]]:
    """The verified plans under `run_dirs` as `EpisodeData` (indices from `start`), and their records."""
    records, files, _ = read_verifications(find_verification_files(run_dirs))
    out = []
    for k, (rec, path) in enumerate(zip(records, files)):
        out.append(EpisodeData(start + k, as_episode_record(rec), path.parent, verification=rec))
    return out, records


def _cell(text: str) -> dict[str, Any]:
    return {"t": text, "v": text}


def verification_tables(records: Sequence[VerificationRecord]) -> list[dict[str, Any]]:
    """The verification report's tables in the overview's form (cells {t, v})."""
    if not records:
        return []
    rep = build_verify_report(records)
    tables = []
    for model in rep.models:
        tables.append({"id": "verify-plans", "title": f"Verified plans: the validator against the simulator — {model}",
                       "header": PLAN_HEADER, "note": PLAN_NOTE,
                       "rows": [[_cell(x) for x in plan_row(c)] for c in rep.plans if c.model == model]})
        tables.append({"id": "verify-steps", "title": f"Verified steps: the validator against the simulator — {model}",
                       "header": STEP_HEADER, "note": STEP_NOTE,
                       "rows": [[_cell(x) for x in step_row(pr, s)] for pr, s in rep.steps
                                if s.model == model and s.steps]})
    return tables
