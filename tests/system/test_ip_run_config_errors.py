"""ip-run, as a user runs it, stops on a misdeclared method fallback with exit code 2 and one line naming the method
file, before writing any record."""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.mark.subprocess
def test_a_misdeclared_fallback_stops_ip_run_in_one_line(tmp_path):
    import os
    import subprocess
    import sys

    p = subprocess.run([str(Path(sys.executable).parent / "ip-run"), "method.no_inverse=[verify_state]",
                        f"hydra.run.dir={tmp_path / 'run'}"], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"})
    err = p.stderr.strip()
    assert p.returncode == 2 and err.count("\n") == 0, p.stderr
    assert "conf/method/inverse_prompt.yaml: no_inverse: step verify_state: the fallback must end in a step " \
           "that writes 'feasible' (e.g. verdict_state)" in err
    assert not (tmp_path / "run" / "episodes.jsonl").exists()
