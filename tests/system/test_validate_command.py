"""ip-validate as a user runs it, in its own process: the installed console script's verdicts and one-line errors, a
batch manifest read from stdin, and a process that only validates loads no model stack (no DSPy, litellm, llama.cpp,
pipelines or signatures)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from support.configs import REPO_ROOT
from support.validation import (
    _files,
    files,  # noqa: F401, F811  (a fixture)
)

REPO = REPO_ROOT

SCRIPT = REPO / ".venv" / "bin" / "ip-validate"

@pytest.mark.subprocess
# -------------------------------------------------------------------------------------------- script
@pytest.mark.skipif(not SCRIPT.exists(), reason="console script not installed (pip install -e . --no-deps)")
def test_console_script(files):
    ok = subprocess.run([SCRIPT, "blocksworld", files["problem"], files["plan"]], capture_output=True, text=True,
                        timeout=600)
    assert ok.returncode == 0 and ok.stdout.startswith("valid") and ok.stderr == ""
    bad = subprocess.run([SCRIPT, files["domain"], files["bad_problem"], files["plan"], "--json"],
                         capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and bad.stdout == "" and bad.stderr.count("\n") == 1 and "Traceback" not in bad.stderr
    assert "bad.pddl:7:" in bad.stderr
    inv = subprocess.run([SCRIPT, files["domain"], files["problem"], files["unknown_object"].with_name("arity.plan")],
                         capture_output=True, text=True, timeout=600)
    assert inv.returncode == 2
    (files["dir"] / "short.plan").write_text("(pickup b1)\n")
    short = subprocess.run([SCRIPT, files["domain"], files["problem"], files["dir"] / "short.plan", "--json"],
                           capture_output=True, text=True, timeout=600)
    assert short.returncode == 1 and json.loads(short.stdout)["unsatisfied_goals"] == ["(on b1 b2)"]


ENV = {**os.environ, "PYTHONPATH": str(REPO), "LITELLM_LOCAL_MODEL_COST_MAP": "True"}

@pytest.mark.subprocess
def test_batch_from_stdin_as_a_process(tmp_path):
    d, prob, good = _files(tmp_path)
    lines = [{"domain": str(d.pddl_path), "problem": str(prob), "plan": str(good), "id": i} for i in range(3)]
    lines[1]["plan_text"] = "(pickup b1)\n"
    del lines[1]["plan"]
    out = subprocess.run([str(Path(sys.executable).parent / "ip-validate"), "--batch", "-"], capture_output=True,
                         text=True, timeout=600, env=ENV, input="".join(json.dumps(x) + "\n" for x in lines))
    assert out.returncode == 1, out.stderr
    rows = [json.loads(x) for x in out.stdout.splitlines()]
    assert [r["valid"] for r in rows] == [True, False, True]
    assert out.stderr.count("\n") == 1 and "3 plans: 2 valid, 1 invalid, 0 bad input" in out.stderr

@pytest.mark.subprocess
def test_the_api_does_not_load_the_model_stack(tmp_path):
    d, prob, good = _files(tmp_path)
    code = (
        "import sys\n"
        "from ip_runtime.validation.validator import validate_plan\n"
        "from ip_runtime.cli.validate import main\n"
        f"r = validate_plan({str(d.pddl_path)!r}, {str(prob)!r}, {str(good)!r})\n"
        f"bad = validate_plan('blocksworld', {str(prob)!r}, '(pickup b2)')\n"
        f"rc = main([{str(d.pddl_path)!r}, {str(prob)!r}, {str(good)!r}])\n"
        "loaded = sorted(m for m in ('dspy', 'litellm', 'llama_cpp', 'pipelines', 'signatures') if m in sys.modules)\n"
        "print(r.valid, r.first_failure, type(r).__name__, bad.valid, rc, loaded)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, env=ENV)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines()[-1] == "True None ValidationResult False 0 []"
