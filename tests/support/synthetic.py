"""`records`, a run directory's episode records as plain JSON, for the tests of lm=synthetic (through the adapter, and
as a sweep over a rate)."""

from __future__ import annotations

import json
from pathlib import Path

from ip_runtime.records.episode import read_jsonl

# ----------------------------------------------------------------------------- the measurement, checked


def records(run_dir: Path) -> list[dict]:
    return [json.loads(json.dumps(r)) for r in read_jsonl(run_dir / "episodes.jsonl")]
