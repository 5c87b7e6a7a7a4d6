"""ip-run jobs against a loopback endpoint, for the job engine, runner, endpoint-fault and resume-after-kill tests:
`overrides`, the ip-run overrides of an offline lm=vllm job at an api_base (no retries, a short `TIMEOUT_S`); `lines`,
the records of a run directory; `ip_run`, the real ip-run entry point started in a subprocess."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")


TIMEOUT_S = 8  # lm.timeout_s: a stalled request is given up after this; a healthy loopback answer takes ms (margin: a busy machine)

def overrides(api_base: str, run_dir: Path, count: int, workers: int, *extra: str) -> list[str]:
    return ["lm=vllm", f"lm.api_base={api_base}", "lm.model=hosted_vllm/loopback", "lm.num_retries=0",
            f"lm.timeout_s={TIMEOUT_S}", "method=no_validator", "translate=false", f"count={count}",
            f"workers={workers}", "cache=false", "progress=false", f"run_dir={run_dir}", *extra]

def lines(run_dir: Path) -> list[dict]:
    path = run_dir / "episodes.jsonl"
    return [json.loads(x) for x in path.read_text(encoding="utf-8").splitlines()] if path.exists() else []

REPO = Path(__file__).resolve().parents[2]

ENV = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True", "PYTHONPATH": str(REPO)}
ENV.pop("VLLM_API_KEY", None)

def ip_run(args: list[str], **kw) -> subprocess.Popen:
    """The real `ip-run` entry point in a subprocess (`run_dir=` given as Hydra's run dir)."""
    args = [f"hydra.run.dir={a.split('=', 1)[1]}" if a.startswith("run_dir=") else a for a in args]
    return subprocess.Popen([sys.executable, "-m", "ip_runtime.cli.run", *args], env=ENV, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)
