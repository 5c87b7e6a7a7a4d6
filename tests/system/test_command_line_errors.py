"""Installed commands run as a user runs them: bad ip-run overrides and a runaway ip-generate size end in one line on
stderr and exit code 2, without a traceback (the size refused up front), and ip-run refuses a method file whose steps
read a field no earlier step writes, naming the file, the step and the field, and writes no episode."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
from support.commands import ENV, _exit2, one_line_error

from ip_runtime.core.errors import InputError
from pipelines.config import load_method


@pytest.mark.subprocess
# ------------------------------------------------------------------------------- 5. runaway generation
def test_ip_generate_refuses_a_runaway_size_up_front(tmp_path: Path, capsys) -> None:
    """main: n=60 ran with no output until killed (here: until the timeout)."""
    from ip_runtime.cli.generate import main as ip_generate

    done = subprocess.run([sys.executable, "-m", "ip_runtime.cli.generate", "n=60", f"out={tmp_path / 'a'}"],
                          capture_output=True, text=True, env=ENV, timeout=600)
    assert done.returncode == 2, done.stderr[-2000:]
    line = one_line_error(done.stderr, "ip-generate")
    assert "n: 60 is above blocksworld's limit of 7" in line and "max_n" in line
    t0 = time.process_time()
    err = _exit2(ip_generate, ["n=1000000", f"out={tmp_path / 'b'}"], capsys, "ip-generate")
    assert "1000000" in err and time.process_time() - t0 < 1
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


BIN = Path(sys.executable).parent

@pytest.mark.subprocess
@pytest.mark.parametrize("steps, step, field", [
    ("[diff_states, invert_action, verdict, check_goal]", "diff_states", "inverted_state"),
    ("[invert_action, diff_states, verdict, check_goal]", "invert_action", "resulting_state"),
])
def test_unworkable_methods_fail_at_load_naming_file_step_and_field(tmp_path, steps, step, field):
    conf = tmp_path / "conf" / "method"
    conf.mkdir(parents=True)
    (conf / "broken.yaml").write_text(f"name: broken\nsteps: {steps}\n")
    with pytest.raises(InputError) as info:
        load_method(conf / "broken.yaml")
    assert f"step {step}: reads {field!r}" in str(info.value)
    # through ip-run: one line, exit 2, the file named
    p = subprocess.run([str(BIN / "ip-run"), f"hydra.searchpath=[file://{tmp_path / 'conf'}]", "method=broken",
                        f"hydra.run.dir={tmp_path / 'run'}"], capture_output=True, text=True, timeout=600,
                       env={**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"})
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip()
    assert err.count("\n") == 0 and "broken.yaml" in err and step in err and field in err
    assert not (tmp_path / "run" / "episodes.jsonl").exists()


@pytest.mark.subprocess
@pytest.mark.parametrize("args, message", [
    (["cont=3"], "cont"),
    (["method=nosuch"], "nosuch"),
    (["n=three"], "n:"),
])
def test_cli_errors_are_one_line_exit_2(args, message, tmp_path):
    p = subprocess.run([str(BIN / "ip-run"), *args, f"hydra.run.dir={tmp_path}"], capture_output=True, text=True,
                       timeout=600, env={**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"})
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("ip-run: error:") and message in err[0] and "Traceback" not in p.stderr
