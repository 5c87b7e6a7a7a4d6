"""Helpers shared by several test modules."""

from __future__ import annotations

import os
from pathlib import Path
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")


DATA = Path(__file__).resolve().parents[1] / "data" / "llmpddl"

LLMPDDL = ["barman", "floortile", "grippers", "storage", "termes", "tyreworld"]
