"""One process per run directory: an OS-level lock on ``<run dir>/.ip-run.lock``.

Two runs appending to one ``episodes.jsonl`` would both run every unfinished episode and both write it.
`hold_run_dir` takes an exclusive `flock` on a lock file inside the directory for as long as the run
lasts. The kernel drops the lock when the holder's file is closed, which includes any death of the
process (``kill -9`` too), so a stale lock never needs cleaning up. The file holds the owner's PID for
the message a second process prints; a run that ends removes it, one that was killed leaves it behind,
harmless.

To run in parallel, give each run its own directory: a sweep (``ip-run -m ...``, one job directory per
combination, ``hydra/launcher=joblib`` for processes) or ``workers=k`` inside one run.
"""

from __future__ import annotations

import errno
import fcntl
import os
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

from ip_runtime.core.errors import InputError, OutputError

__all__ = ["LOCK_FILE", "RunDirBusy", "hold_run_dir"]

LOCK_FILE = ".ip-run.lock"


class RunDirBusy(InputError):
    """Another live process owns the run directory."""

    def __init__(self, run_dir: Path, pid: int | None) -> None:
        owner = f"process {pid}" if pid else "another process"
        super().__init__(
            f"run directory is in use by {owner} (another ip-run); wait for it to finish, or run in parallel "
            "with a sweep (ip-run -m ..., one directory per job) or workers=k inside one run",
            source=str(run_dir),
        )
        self.pid = pid


def _owner(fd: int) -> int | None:
    # the owner writes its PID right after locking: give it a moment before giving up on the number
    for _ in range(20):
        try:
            text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        except OSError:
            return None
        if text.isdigit():
            return int(text)
        time.sleep(0.01)
    return None


@contextmanager
def hold_run_dir(run_dir: str | Path) -> Iterator[Path]:
    """Create `run_dir` if needed and own it until the block ends; `RunDirBusy` if another process does."""
    d = Path(run_dir)
    path = d / LOCK_FILE
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError.of(exc, d, "cannot create the run directory") from None
    fd = _lock(d, path)
    try:
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
        except OSError:
            pass  # a full disk: the lock holds all the same, only the PID in the message is lost
        yield d
    finally:
        # unlinked while still locked, so that a process that opened it meanwhile sees a stale file and
        # retries (see `_lock`); a failed run leaves its directory as it found it
        try:
            os.unlink(path)
        except OSError:
            pass
        os.close(fd)  # releases the lock


def _lock(d: Path, path: Path) -> int:
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            raise OutputError.of(exc, path, "cannot create the lock file") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            pid = _owner(fd) if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES) else None
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise RunDirBusy(d, pid) from None
            raise OutputError.of(exc, path, "cannot lock the run directory") from None
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # the owner finished and unlinked this file between our open and our lock: again
