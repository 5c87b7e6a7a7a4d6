"""Hand-written episode records with known figures, for the report tests (tables, render, ip-report) and the record
readers: `fixture_records` (per cell the successes, verdict confusions, attempts and costs the tests recompute by hand,
a second model, one episode's step confusion), `rec` and `step` to make such records, and the `run_dir` fixture: the
records split over two job directories, with a duplicate, a line that is no record and a torn last line."""

from __future__ import annotations

from pathlib import Path

import pytest

from ip_runtime.records.episode import EpisodeRecord, StepRecord, append_jsonl


def rec(domain: str, n: int, i: int, method: str, success: bool, accepted: bool | None, *,
        model: str = "m1", attempts: int = 1, steps: list[StepRecord] | None = None, **kw) -> EpisodeRecord:
    return EpisodeRecord(domain=domain, n=n, problem_id=f"p{i:02d}", seed=0, method=method, model=model,
                         success=success, validator_accepted=accepted, attempts=attempts, plan=[],
                         steps=steps or [], **kw)

def step(verdict: bool | None, applicable: bool | None, correct: bool | None) -> StepRecord:
    return StepRecord(attempt=1, index=0, action="(pickup b1)", verdict=verdict, applicable=applicable,
                      claimed_state_correct=correct)

def fixture_records() -> list[EpisodeRecord]:
    rs: list[EpisodeRecord] = []
    # blocksworld N=3, inverse_prompt: 15/20 solved; verdicts TP=12, FN=3 (solved), TN=2, FP=3 (failed)
    for i in range(20):
        ok = i < 15
        accepted = (i < 12) if ok else (i >= 17)
        rs.append(rec("blocksworld", 3, i, "inverse_prompt", ok, accepted, attempts=1 + i % 3,
                      lm_calls=10, prompt_tokens=100, completion_tokens=20, wall_s=0.5))
    # blocksworld N=3, no_validator: 10/20, no verdicts; attempts always 1
    for i in range(20):
        rs.append(rec("blocksworld", 3, i, "no_validator", i % 2 == 0, None, lm_calls=2, prompt_tokens=50,
                      completion_tokens=10, wall_s=0.1))
    # ballmoving N=4: inverse_prompt 0/10 (all rejected: TN=10), no_validator 5/10
    for i in range(10):
        rs.append(rec("ballmoving", 4, i, "inverse_prompt", False, False, attempts=11, lm_calls=30,
                      prompt_tokens=300, completion_tokens=60, wall_s=1.0, error="boom" if i == 0 else None))
        rs.append(rec("ballmoving", 4, i, "no_validator", i < 5, None, lm_calls=2, prompt_tokens=50,
                      completion_tokens=10, wall_s=0.1))
    # an ablation and self_correction, on one scenario, to check column order
    rs.append(rec("ballmoving", 4, 0, "ip_ablation", True, True))
    rs.append(rec("ballmoving", 4, 0, "self_correction", True, None))
    # per-step confusion on one self_correction episode of blocksworld
    rs.append(rec("blocksworld", 3, 0, "self_correction", False, True, steps=[
        step(True, True, True),  # true accept
        step(True, False, None),  # false accept: not applicable
        step(True, None, None),  # false accept: did not parse
        step(True, True, False),  # false accept: claimed state wrong
        step(False, True, True),  # false reject
        step(False, True, False),  # true reject
        step(False, False, None),  # true reject
        step(None, True, True),  # no verdict: not counted
    ]))
    # a second model
    rs.append(rec("cooking", 3, 0, "inverse_prompt", True, True, model="m2"))
    return rs

@pytest.fixture()
def run_dir(tmp_path: Path) -> Path:
    d = tmp_path / "run"
    (d / "0").mkdir(parents=True)
    (d / "1").mkdir()
    recs = fixture_records()
    half = len(recs) // 2
    for r in recs[:half]:
        append_jsonl(d / "0" / "episodes.jsonl", r)
    for r in recs[half:]:
        append_jsonl(d / "1" / "episodes.jsonl", r)
    # a duplicate of an episode in another job's file, a non-record line and a torn last line
    append_jsonl(d / "1" / "episodes.jsonl", recs[0])
    append_jsonl(d / "1" / "episodes.jsonl", {"not": "a record"})
    with (d / "1" / "episodes.jsonl").open("a") as fh:
        fh.write(recs[1].model_dump_json()[:40])
    return d
