"""`ip_runtime.core.runlock`: `hold_run_dir` refuses a second holder with a one-line message naming the owning process,
and removes its lock when the block ends."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest

from ip_runtime.core.runlock import LOCK_FILE, RunDirBusy, hold_run_dir


# ----------------------------------------------------------------------------------- 1. one run per dir
def test_lock_refuses_a_second_holder_and_names_the_owner(tmp_path: Path) -> None:
    with hold_run_dir(tmp_path / "run") as d:
        assert (d / LOCK_FILE).read_text().strip() == str(os.getpid())
        with pytest.raises(RunDirBusy) as exc:
            with hold_run_dir(tmp_path / "run"):
                pass
        assert str(tmp_path / "run") in str(exc.value) and f"process {os.getpid()}" in str(exc.value)
        assert "\n" not in str(exc.value)
    assert not (tmp_path / "run" / LOCK_FILE).exists()  # a finished run leaves its directory as it was
    with hold_run_dir(tmp_path / "run"):  # released when the block ends
        pass
