"""Old home of `FlakyLLM`: it lives in tests/support/loopback.py now, beside `LoopbackLLM` (one handler).

Kept so that a script written against ``from flaky_llm import ...`` still imports; new code puts tests/ on
sys.path and imports `support.loopback`. Delete once nothing imports it.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from support.loopback import FAULTS, CAMPAIGN_RATES, FlakyLLM, refused_api_base  # noqa: E402, F401
