"""`cli`: an installed console script (beside this Python) run with its arguments, offline and its output captured, for
the system tests that run ip-generate and ip-validate."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")


BIN = Path(sys.executable).parent

ENV = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}

def cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN / args[0]), *args[1:]], capture_output=True, text=True, timeout=600, env=ENV,
                          cwd=cwd)
