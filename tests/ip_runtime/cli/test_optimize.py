"""`ip_runtime.cli.optimize`: bad input to ip-optimize (an unknown step, optimizer or key, GEPA without a reflection LM,
an argument that is not key=value) exits 2 with one line on stderr."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest

from ip_runtime.cli.optimize import main as optimize_cli


@pytest.mark.parametrize("args, message", [
    (["step=fly"], "unknown or unsupported step 'fly'"),
    (["optimizer=sgd"], "optimizer"),
    (["optimizer=gepa"], "reflection_lm"),
    (["nosuchkey=1"], "nosuchkey"),
    (["count"], "expected key=value"),
])
def test_bad_input_exits_2_with_one_line(args, message, capsys):
    assert optimize_cli(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("ip-optimize: error:") and message in err and err.count("\n") == 1
