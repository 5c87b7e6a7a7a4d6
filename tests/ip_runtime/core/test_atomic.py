"""`ip_runtime.core.atomic`: a write that fails half-way (the disk full at fsync) raises, keeps the old content and
leaves no temporary file; the next write replaces the file."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest


def test_an_atomic_write_that_fails_leaves_the_old_file_and_no_temporary(tmp_path: Path, monkeypatch) -> None:
    """summary.json, problem files: a write that fails half-way (here: the disk fills at fsync) raises,
    keeps the old content and removes its temporary file (main left `.summary.json.PID.tmp` behind)."""
    import errno

    import ip_runtime.core.atomic as atomic

    target = tmp_path / "summary.json"
    target.write_text("old\n", encoding="utf-8")

    def full(_fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", full)
    with pytest.raises(OSError, match="No space"):
        atomic.write_text_atomic(target, "new\n" * 1000)
    assert target.read_text(encoding="utf-8") == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]
    monkeypatch.undo()
    atomic.write_text_atomic(target, "new\n")
    assert target.read_text(encoding="utf-8") == "new\n" and len(list(tmp_path.iterdir())) == 1
