"""The public IPC domains of tests/data/ipc (`DATA`) and `copy`, which copies one (or any folder) under a test's
tmp_path, for the tests of data-only domains (demos, generators, inverse maps, domains, ip-validate, runs)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")


DATA = Path(__file__).resolve().parents[1] / "data" / "ipc"

def copy(tmp_path: Path, name: str, src: Path | None = None) -> Path:
    dst = tmp_path / name
    shutil.copytree(src or DATA / name, dst)
    return dst
