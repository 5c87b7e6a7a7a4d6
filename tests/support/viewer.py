"""The viewer's test runs: the `sweep` fixture, two real runs (InversePrompt with mistakes, and No validator) in a
sweep-shaped folder, and `records`, every episode record under a folder. Used by the viewer's data and page tests, the
browser tests and the ip-view command test."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest

from ip_runtime.records.episode import read_jsonl
from support.synthetic_runs import make_run


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two real runs (InversePrompt with mistakes, and No validator) in a sweep-shaped folder."""
    root = tmp_path_factory.mktemp("sweep")
    make_run(root / "0", "blocksworld", 3, 4, "inverse_prompt", modes=["wrong_state", "false_accept", "bad_translation", "ok"])
    make_run(root / "1", "blocksworld", 3, 2, "no_validator")
    return root

def records(root: Path) -> list[dict]:
    return [r for f in sorted(root.rglob("episodes.jsonl")) for r in read_jsonl(f)]
