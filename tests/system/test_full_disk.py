"""ip-run and ip-generate on a really full filesystem (a small tmpfs, so root only): one line and exit 2, no temporary
file left, and after the mount grows the same commands complete exactly the planned episodes and problems."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
from support.commands import _oracle_build, run_args
from support.configs import composed
from support.records import keys


def _small_tmpfs(where: Path, size: str) -> bool:
    where.mkdir()
    try:
        done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                              capture_output=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return done.returncode == 0

@pytest.mark.subprocess
@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="mounting a tmpfs needs root")
@pytest.mark.parametrize("size", ["64k", "120k", "200k"])  # full in problems/, in transcripts, in records
def test_a_really_full_disk(size: str, tmp_path: Path, monkeypatch, capsys) -> None:
    """ip-run and ip-generate on a small tmpfs: one line and exit 2, no temporary file left; after the
    mount grows, the same commands complete exactly the planned episodes and problems (main: exit 1 with
    1 to 38 tracebacks, pNN.pddl.tmp left behind, a torn record)."""
    import ip_runtime.lm.session as session
    from ip_runtime.cli.generate import main as ip_generate
    from ip_runtime.cli.run import _job

    mnt = tmp_path / "small"
    if not _small_tmpfs(mnt, size):
        pytest.skip("cannot mount a tmpfs here (the injected-error tests above cover the code path)")
    try:
        run_dir = mnt / "run"
        cfg = composed(run_args(run_dir, count=8)[:-1] + [f"run_dir={run_dir}"])
        monkeypatch.setattr(session, "build_lm", _oracle_build(8))
        with pytest.raises(SystemExit) as exc:
            _job(cfg)
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert err.startswith("ip-run: error: ") and len(err.strip().splitlines()) == 1, err
        assert "No space left on device" in err
        assert not list(mnt.rglob("*.tmp"))
        assert ip_generate(["count=40", f"out={mnt / 'set'}"]) == 2
        err = capsys.readouterr().err
        assert "No space left on device" in err and len(err.strip().splitlines()) == 1, err
        assert not list(mnt.rglob("*.tmp"))

        subprocess.run(["mount", "-o", "remount,size=8m", str(mnt)], check=True, capture_output=True, timeout=10)
        _job(cfg)
        after = keys(run_dir / "episodes.jsonl")
        assert len(after) == 8 and len(set(after)) == 8
        assert ip_generate(["count=40", f"out={mnt / 'set'}"]) == 0
        assert len(list((mnt / "set").glob("p*.plan"))) == 40
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True, timeout=10)
