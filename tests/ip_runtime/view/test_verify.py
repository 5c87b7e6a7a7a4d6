"""`ip_runtime.view.verify`: hand-made verification records shown as one-attempt episodes (success the simulator's
`valid`, the validator's `accepted`, every shared field carried over), what only a verification has passed beside
them, the verified plans of run directories numbered from a start index, and the overview's verification tables
(one plan and one step table per model, cells ``{t, v}``, a steps table without unjudged rows)."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from pathlib import Path

from ip_runtime.records.episode import EpisodeRecord, StepRecord
from ip_runtime.records.verification import (
    VERIFICATIONS,
    VerificationRecord,
    verification_key,
)
from ip_runtime.report.verify import PLAN_HEADER, PLAN_NOTE, STEP_HEADER, STEP_NOTE
from ip_runtime.view.verify import (
    as_episode_record,
    verification_episodes,
    verification_extra,
    verification_tables,
)


def step(index: int, verdict: bool | None, applicable: bool | None = True, correct: bool | None = True) -> StepRecord:
    return StepRecord(attempt=1, index=index, action=f"(a{index})", verdict=verdict, applicable=applicable,
                      claimed_state_correct=correct)


def rec(ident: str, model: str = "m1", method: str = "external_validator", **fields) -> VerificationRecord:
    return VerificationRecord(id=ident, key=verification_key(ident, method, model), method=method, model=model,
                              domain="blocksworld", **fields)


FULL = rec("bw-p01-2", n=3, source="plans.jsonl:3", claims="true", all_steps=True, plan=["(a0)", "(a1)"],
           valid=False, goal_reached=None, accepted=False, goal_check=None, first_invalid_step=1,
           first_rejected_step=1, steps=[step(0, True), step(1, False, applicable=False)], lm_calls=4, lm_requests=5,
           lm_failed_requests=1, prompt_tokens=100, completion_tokens=20, reasoning_tokens=7, wall_s=1.5,
           error=None, domain_file="/d/domain.pddl", problem_file="/d/p01.pddl", task_text="stack a on b",
           names=True, config_hash="abc")


def write(path: Path, *records: VerificationRecord) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(r.model_dump_json() + "\n" for r in records))
    return path


# ------------------------------------------------------------------------------------------ one record
def test_a_verification_becomes_a_one_attempt_episode_record():
    e = as_episode_record(FULL)
    assert isinstance(e, EpisodeRecord)
    assert (e.domain, e.n, e.problem_id, e.seed, e.method, e.model, e.attempts) == (
        "blocksworld", 3, "bw-p01-2", 0, "external_validator", "m1", 1)
    assert (e.success, e.validator_accepted, e.goal_check, e.plan, e.steps) == (False, False, None, ["(a0)", "(a1)"],
                                                                                FULL.steps)
    assert (e.lm_calls, e.lm_requests, e.lm_failed_requests, e.prompt_tokens, e.completion_tokens,
            e.reasoning_tokens, e.wall_s) == (4, 5, 1, 100, 20, 7, 1.5)
    assert (e.domain_file, e.problem_file, e.config_hash, e.key, e.error) == (
        "/d/domain.pddl", "/d/p01.pddl", "abc", "verify/bw-p01-2/external_validator/m1", None)


def test_success_is_the_simulators_verdict_and_an_unjudged_plan_failed():
    assert as_episode_record(rec("p", valid=True, accepted=False)).success is True
    unjudged = as_episode_record(rec("p", error="infrastructure error: timeout"))
    assert (unjudged.success, unjudged.validator_accepted, unjudged.error) == (
        False, None, "infrastructure error: timeout")


def test_what_only_a_verification_has_travels_beside_the_episode():
    assert verification_extra(FULL) == {
        "id": "bw-p01-2", "source": "plans.jsonl:3", "claims": "true", "all_steps": True, "valid": False,
        "goal_reached": None, "accepted": False, "first_invalid_step": 1, "first_rejected_step": 1, "names": True,
        "task_text": "stack a on b", "plan_length": 2}


# ------------------------------------------------------------------------------------------ run directories
def test_the_verified_plans_of_run_directories_are_numbered_from_start(tmp_path):
    a = write(tmp_path / "runs" / "a" / VERIFICATIONS, rec("p1", valid=True), rec("p2", valid=False))
    b = write(tmp_path / "runs" / "b" / "nested" / VERIFICATIONS, rec("p3", valid=True))
    episodes, records = verification_episodes([tmp_path / "runs"], start=5)
    assert [r.id for r in records] == ["p1", "p2", "p3"]
    assert [(e.index, e.record.problem_id, e.run_dir, e.kind) for e in episodes] == [
        (5, "p1", a.parent, "verification"), (6, "p2", a.parent, "verification"),
        (7, "p3", b.parent, "verification")]
    assert [e.verification for e in episodes] == records
    assert [e.key for e in episodes] == [verification_key(i, "external_validator", "m1") for i in ("p1", "p2", "p3")]


def test_a_run_directory_named_twice_or_without_verifications_adds_nothing(tmp_path):
    write(tmp_path / "a" / VERIFICATIONS, rec("p1"))
    (tmp_path / "empty").mkdir()
    episodes, records = verification_episodes([tmp_path / "a", tmp_path / "a" / VERIFICATIONS, tmp_path / "empty"], 0)
    assert [(e.index, e.record.problem_id) for e in episodes] == [(0, "p1")] and len(records) == 1
    assert verification_episodes([tmp_path / "empty", tmp_path / "nowhere"], 3) == ([], [])


# ------------------------------------------------------------------------------------------ tables
def test_no_records_no_tables():
    assert verification_tables([]) == []


def test_one_plan_and_one_step_table_per_model_in_cells():
    records = [
        rec("p1", valid=True, accepted=True, steps=[step(0, True), step(1, True)]),
        rec("p2", valid=False, accepted=False, first_invalid_step=1, first_rejected_step=1,
            steps=[step(0, True), step(1, False, applicable=False)]),
        rec("p1", model="m0", valid=True, accepted=False),  # no step judged
    ]
    tables = verification_tables(records)
    assert [(t["id"], t["title"]) for t in tables] == [
        ("verify-plans", "Verified plans: the validator against the simulator — m0"),
        ("verify-steps", "Verified steps: the validator against the simulator — m0"),
        ("verify-plans", "Verified plans: the validator against the simulator — m1"),
        ("verify-steps", "Verified steps: the validator against the simulator — m1"),
    ]
    assert [(t["header"], t["note"]) for t in tables] == [(PLAN_HEADER, PLAN_NOTE), (STEP_HEADER, STEP_NOTE)] * 2
    assert all(c["t"] == c["v"] and set(c) == {"t", "v"} for t in tables for row in t["rows"] for c in row)
    text = [[[c["t"] for c in row] for row in t["rows"]] for t in tables]
    assert text[1] == []  # m0's only plan has no judged step: no row
    # m0: one valid plan rejected (a false reject); m1: a valid plan accepted, an invalid one rejected at its first
    # invalid step; 4 judged steps, one of them inapplicable and rejected
    assert text[0] == [["External validator", "effects", "all", "1", "1", "0/1 = 0.0% [0.0–79.3]", "—",
                        "1/1 = 100.0% [20.7–100.0]", "—", "0.00", "0", "0"]]
    assert text[2] == [["External validator", "effects", "all", "2", "1", "2/2 = 100.0% [34.2–100.0]",
                        "0/1 = 0.0% [0.0–79.3]", "0/1 = 0.0% [0.0–79.3]", "1/1 = 100.0% [20.7–100.0]", "0.00", "0",
                        "0"]]
    assert text[3] == [["External validator", "effects", "all", "4", "1", "0/1 = 0.0% [0.0–79.3]",
                        "0/1 = 0.0% [0.0–79.3]", "3", "0/3 = 0.0% [0.0–56.1]", "4/4 = 100.0% [51.0–100.0]"]]


def test_plans_of_two_domains_get_a_row_each_beside_all():
    records = [rec("p1", valid=True, accepted=True),
               VerificationRecord(**{**rec("p2", valid=True, accepted=True).model_dump(), "domain": "gripper"})]
    (plans, _steps) = verification_tables(records)
    assert [[c["t"] for c in row][2:4] for row in plans["rows"]] == [["all", "2"], ["blocksworld", "1"],
                                                                     ["gripper", "1"]]
