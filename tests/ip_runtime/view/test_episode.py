"""`ip_runtime.view.episode`: calls tied to the steps they served by their attempt and step-index tags: every model call
of a planning pass carries them (one planner call per step record, answering with its action) and the viewer looks each
call's step up by them."""

from __future__ import annotations

import json
import os
from pathlib import Path

from support.execution_runs import symbolic_run  # noqa: F401, F811  (a fixture)

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.execution_runs import _record

from ip_runtime.lm import read_transcript
from ip_runtime.view import align_calls, collect


def test_every_call_names_its_attempt_and_step(symbolic_run: Path) -> None:
    rec = _record(symbolic_run)
    calls = read_transcript(symbolic_run / "transcripts.jsonl")
    steps = rec["steps"]
    for c in calls:
        tags = c["tags"]
        if tags["step"] == "translate":
            assert "attempt" not in tags and "step_index" not in tags
            continue
        assert 1 <= tags["attempt"] <= rec["attempts"], tags
    for s in steps:  # each step record has its planner call, answering with the step's action
        mine = [c for c in calls if c["tags"].get("attempt") == s["attempt"] and c["tags"].get("step_index") == s["index"]]
        planner = [c for c in mine if c["tags"]["step"] in ("plan_next", "replan_next")]
        assert len(planner) == 1 and json.loads(planner[0]["response"])["action"] == s["action"]
        assert len(mine) >= 2  # and its validator's call
    # the viewer ties calls to steps by these tags: every call with a step_index lands on that step's record
    ep = collect([symbolic_run]).episodes[0]
    where = align_calls(ep.record.steps, ep.calls)
    for c, w in zip(ep.calls, where):
        t = c["tags"]
        if w["step"] is not None:
            r = ep.record.steps[w["step"]]
            assert (r.attempt, r.index) == (t["attempt"], t["step_index"])
        assert w.get("exact") is True
        if t["step"] != "translate":
            assert w["attempt"] == t["attempt"]
