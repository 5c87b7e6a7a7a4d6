"""Helpers shared by several test modules."""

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
