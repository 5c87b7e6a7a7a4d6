"""One way to write a whole file so that readers see the old file or the new one, never a part of it."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path
from typing import Any

__all__ = ["write_text_atomic", "write_json_atomic"]


def write_text_atomic(path: Path, text: str, *, fsync: bool = True) -> None:
    """Write `text` to a temporary file beside `path` (named by process and thread, so concurrent writers
    never share one), flush it to disk and rename it over `path`. On any failure (a full disk, a
    signal) the temporary file is removed and the error raised; `path` keeps its old content."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{threading.get_ident()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            if fsync:
                os.fsync(handle.fileno())
        tmp.replace(path)
    except BaseException:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        raise


def write_json_atomic(path: Path, data: Any) -> None:
    """`data` as indented, key-sorted JSON, written as `write_text_atomic` writes."""
    write_text_atomic(path, json.dumps(data, indent=2, sort_keys=True) + "\n")
