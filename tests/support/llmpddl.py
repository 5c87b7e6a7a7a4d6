"""LLM+P's six published domains as shipped in tests/data/llmpddl (`DATA`, `LLMPDDL`), for the planner, Fast Downward,
generator, classical-step and every-method tests and benchmarks/bench_every_method.py."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")


DATA = Path(__file__).resolve().parents[1] / "data" / "llmpddl"

LLMPDDL = ["barman", "floortile", "grippers", "storage", "termes", "tyreworld"]
