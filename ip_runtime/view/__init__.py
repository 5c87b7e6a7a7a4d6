"""The run viewer: one static page per run or sweep (`ip-view RUN_DIR...`, `ip-report --html`).

    from ip_runtime.view import build_view
    page = build_view(["multirun/2026-12-16/14-00-00"])      # -> .../view.html, view_files/

The page opens from disk with no server and no network; see `page` for its layout and `data` for how
records and transcripts are tied together.
"""

from __future__ import annotations

import logging
from pathlib import Path

from ip_runtime.view.data import ViewData, align_calls, collect
from ip_runtime.view.page import FILES_DIR, PAGE, build_view, write_view

__all__ = ["build_view", "write_view", "collect", "align_calls", "ViewData", "PAGE", "FILES_DIR", "write_run_view"]

log = logging.getLogger(__name__)


def write_run_view(run_dir: str | Path) -> Path | None:
    """The page of one finished run, written into its directory; None (with a warning) if it cannot be
    written: the viewer must never turn a finished run into a failed one."""
    try:
        return build_view([run_dir])
    except Exception as exc:  # noqa: BLE001 - a page is a convenience; the records are the result
        log.warning("could not write the run viewer page into %s: %s: %s", run_dir, type(exc).__name__, exc)
        return None
