"""Old home of the loopback endpoints: they live in tests/support/loopback.py now (one request handler).

Kept so that a script written against ``from loopback_llm import ...`` still imports; new code puts tests/
on sys.path and imports `support.loopback`. Delete once nothing imports it.

    python tests/support/loopback.py [delay] [seconds]      # serve by hand
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from support.loopback import LlamaCppServer, LoopbackLLM, answer_for, free_port  # noqa: E402, F401
