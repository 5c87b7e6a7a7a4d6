"""A full disk without a small mount, for the record-file tests and ip-run's full-disk test: `_FullDiskOS`, an `os`
stand-in for ip_runtime.records.episode whose `write` reaches the disk a given number of times, short-writes once, then
fails with ENOSPC (nothing else in the process is touched); `record`, an episode record to write."""

from __future__ import annotations

import errno
import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.records.episode import EpisodeRecord


def record(problem_id: str = "p01", **kw) -> EpisodeRecord:
    base = dict(domain="blocksworld", n=3, problem_id=problem_id, seed=0, method="no_validator", model="m",
                success=True, validator_accepted=None, attempts=1, plan=["(pickup b1)"], key=f"k/{problem_id}")
    return EpisodeRecord(**{**base, **kw})

# ---------------------------------------------------------------------------------------- 3. full disk
class _FullDiskOS:
    """`os` for ip_runtime.records.episode, whose `write` reaches the disk `room` more times, short-writes once,
    then fails with ENOSPC (only the record writer sees it: nothing else in the process is touched)."""

    def __init__(self, room: int) -> None:
        self.room = room

    def __getattr__(self, name):
        return getattr(os, name)

    def write(self, fd, data):
        self.room -= 1
        if self.room >= 0:
            return os.write(fd, data)
        if self.room == -1:
            return os.write(fd, bytes(data)[: len(data) // 3])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
