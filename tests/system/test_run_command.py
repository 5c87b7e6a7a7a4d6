"""ip-run as a process: a Hydra sweep over a synthetic error rate is one job per rate, each naming its rate."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from support.configs import REPO_ROOT

# ----------------------------------------------------------------------------- the measurement, checked
from support.synthetic import records

from ip_runtime.lm.synthetic import parse_label

ROOT = REPO_ROOT

@pytest.mark.subprocess
def test_a_sweep_over_a_rate_is_one_job_per_rate(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
    out = subprocess.run([sys.executable, "-m", "ip_runtime.cli.run", "-m", "lm=synthetic",
                          "lm.errors.false_accept=0,0.3", "count=1", "progress=false",
                          f"hydra.sweep.dir={tmp_path}"], cwd=ROOT, env=env, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    models = sorted(r["model"] for d in sorted(tmp_path.glob("[0-9]*")) for r in records(d))
    assert [parse_label(m)["false_accept"] for m in models] == [0.0, 0.3]
