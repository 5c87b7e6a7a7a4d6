"""ip-view and ip-report --html as processes: the page written where asked, and bad input (a missing directory, no
argument) as a short message and exit 2, without a traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from support.viewer import sweep  # noqa: F401, F811  (a fixture)

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest

from ip_runtime.view import PAGE


@pytest.mark.subprocess
def test_cli_view_and_report_html(sweep: Path, tmp_path: Path) -> None:
    out = tmp_path / "v"
    proc = subprocess.run([sys.executable, "-m", "ip_runtime.cli.view", str(sweep), "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()) == out / PAGE and (out / PAGE).is_file()
    rep = tmp_path / "r"
    proc = subprocess.run([sys.executable, "-m", "ip_runtime.cli.report", str(sweep), "--out", str(rep), "--html", "-q"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (rep / PAGE).is_file() and (rep / "report.md").is_file()
    assert "viewer ->" in proc.stderr

@pytest.mark.subprocess
@pytest.mark.parametrize("args", [["/no/such/dir"], []])
def test_cli_bad_input_is_one_line_exit_2(args: list[str], tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "ip_runtime.cli.view", *args], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) <= 3
