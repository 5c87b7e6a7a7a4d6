"""Helpers for the tests of the commands (tests/ip_runtime/cli, tests/system): `ENV`, an environment in which a child
process imports the repository and tests/support offline; `run_args`, the ip-run overrides of a small offline run into a
directory; `one_line_error` and `_exit2`, which check that a command failed with one ``prog: error:`` line (a child's
stderr, or a main called in-process returning 2); the `binary_file` fixture; and `_oracle_build`, a `build_lm` stand-in
that answers with the simulator's oracle."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest

from support.scripted import oracle_factory

TESTS = Path(__file__).resolve().parents[1]

REPO = TESTS.parent

ENV = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True", "PYTHONPATH": f"{REPO}{os.pathsep}{TESTS}"}

def run_args(run_dir: Path, count: int = 2, method: str = "no_validator") -> list[str]:
    return [f"method={method}", f"count={count}", "translate=false", "cache=false", "progress=false",
            f"hydra.run.dir={run_dir}"]

def one_line_error(stderr: str, prog: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith(f"{prog}: error: ")]
    assert errors, stderr[-2000:]
    assert "Traceback" not in stderr, stderr[-3000:]
    return errors[-1]

def _exit2(main, argv: list[str], capsys, prog: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{prog}: error: ") and len(err.strip().splitlines()) == 1, err
    return err

# --------------------------------------------------------------------------- 4. paths: exit 2, one line
@pytest.fixture()
def binary_file(tmp_path: Path) -> Path:
    p = tmp_path / "binary"
    p.write_bytes(bytes(range(256)) * 4)
    return p

def _oracle_build(count: int):
    factory = oracle_factory("blocksworld", count=count)
    return lambda cfg, transcript=None, **kw: factory(transcript)
