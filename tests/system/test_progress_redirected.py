"""A whole run in a child Python process whose stderr is a file logs plain progress lines (the start, one per episode
end, the finish) beside the summary on stdout."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from support.configs import REPO_ROOT

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest

REPO = REPO_ROOT

@pytest.mark.subprocess
def test_ip_run_redirected_logs_progress(tmp_path: Path) -> None:
    """A real run whose stderr is a file: one line per episode end, beside the summary on stdout."""
    script = (
        "import sys; sys.path[:0] = [%r, %r]\n"
        "from support.configs import composed\n"
        "from support.scripted import oracle_factory\n"
        "from ip_runtime.run.job import run, format_summary\n"
        "s = run(composed(['count=2', 'run_dir=%s']), lm_factory=oracle_factory('blocksworld', count=2))\n"
        "print(format_summary(s))\n"
    ) % (str(REPO / "tests"), str(REPO), str(tmp_path))
    err = tmp_path / "stderr.log"
    with err.open("w") as fh:
        proc = subprocess.run([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=fh, text=True,
                              timeout=300, cwd=REPO)
    assert proc.returncode == 0, err.read_text()[-2000:]
    lines = [ln for ln in err.read_text().splitlines() if ln.startswith("ip-run: inverse_prompt blocksworld n=3:")]
    assert len(lines) == 4, err.read_text()  # started, two episode ends, finished
    assert "(episode p01 solved)" in lines[1] and "2/2 episodes, 2 solved" in lines[2]
    assert "viewer:" in proc.stdout
