"""`ip_runtime.cli.generate`: ip-generate run in-process ends a bad path (an unwritable or unreadable output, a binary
domain file, an empty ``out``) in one line and exit 2, and reports its progress as problems get reference plans."""

from __future__ import annotations

import os
from pathlib import Path

from support.commands import binary_file  # noqa: F401, F811  (a fixture)

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.commands import _exit2

from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate


def test_ip_generate_bad_paths(tmp_path: Path, binary_file: Path, capsys) -> None:
    from ip_runtime.cli.generate import main as ip_generate

    err = _exit2(ip_generate, ["count=1", f"out={binary_file}"], capsys, "ip-generate")
    assert str(binary_file) in err
    _exit2(ip_generate, ["count=1", "out=/proc/ip-generate-test"], capsys, "ip-generate")
    err = _exit2(ip_generate, [f"domain={binary_file}", "count=1", f"out={tmp_path / 'o'}"], capsys, "ip-generate")
    assert str(binary_file) in err
    err = _exit2(ip_generate, ["count=1", "out="], capsys, "ip-generate")
    assert "out:" in err
    assert not Path("outputs").exists() or not any(Path("outputs/problems").glob("blocksworld-n3-s0*"))

def test_generation_reports_progress(capsys) -> None:
    from ip_runtime.cli.generate import _Progress

    calls = []
    generate(load_domain("blocksworld"), 3, 3, 0, progress=lambda *a: calls.append(a))
    assert [c[:2] for c in calls] == [(1, 3), (2, 3), (3, 3)]
    show = _Progress("blocksworld", 7, after_s=2.0, every_s=5.0)
    for done, elapsed in ((1, 0.5), (2, 1.5), (3, 2.5), (4, 4.0), (5, 8.0), (6, 9.0)):
        show(done, 6, elapsed)
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["ip-generate: blocksworld n=7: 3/6 problems with reference plans, 2 s",
                     "ip-generate: blocksworld n=7: 5/6 problems with reference plans, 8 s",
                     "ip-generate: blocksworld n=7: 6/6 problems with reference plans, 9 s"]
