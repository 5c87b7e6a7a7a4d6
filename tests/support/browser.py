"""The browser the viewer's tests drive: Debian's headless Chromium (`CHROMIUM`, or None where it is missing: the tests
that need it are skipped with `NO_CHROMIUM`, as the conftest's `chromium` fixture does) and `dump`: a page's DOM after
its scripts ran. Used by the browser tests of tests/system."""

from __future__ import annotations

import os
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
NO_CHROMIUM = "no chromium on PATH (scripts/setup.sh installs Debian's package as root)"

class _Dom(HTMLParser):
    """Just enough of the dumped DOM: elements by id, by class, and their attributes."""

    def __init__(self) -> None:
        super().__init__()
        self.elements: list[tuple[str, dict[str, str]]] = []
        self.html = ""

    def feed(self, data: str) -> None:
        self.html += data
        super().feed(data)

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.elements.append((tag, {k: v or "" for k, v in attrs}))

    def by_id(self, ident: str) -> dict[str, str] | None:
        return next((a for _, a in self.elements if a.get("id") == ident), None)

    def by_class(self, name: str, tag: str | None = None) -> list[dict[str, str]]:
        return [a for t, a in self.elements if name in a.get("class", "").split() and (tag is None or t == tag)]

    def body(self) -> dict[str, str]:
        return next(a for t, a in self.elements if t == "body")

def dump(page: Path, hash_: str = "", budget_ms: int = 4000) -> _Dom:
    """The DOM of `page` (at `#hash_`) once its scripts ran in headless Chromium (skipped where none is installed)."""
    if CHROMIUM is None:
        pytest.skip(NO_CHROMIUM)
    url = page.resolve().as_uri() + (f"#{hash_}" if hash_ else "")
    proc = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                           "--no-first-run", "--user-data-dir=" + str(page.parent / ".chromium-profile"),
                           f"--virtual-time-budget={budget_ms}", "--dump-dom", url],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = _Dom()
    dom.feed(proc.stdout)
    assert dom.body().get("data-ready") == "1", proc.stdout[:2000]
    return dom
