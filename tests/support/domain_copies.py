"""Copies of a shipped domain folder to edit, for the domain, inverse-map check and external validator tests: `_copy`
copies domains/<name> under a test's tmp_path, and `_edit` rewrites its domain.yaml through a function of the YAML."""

from __future__ import annotations

import shutil
from pathlib import Path

import yaml

from ip_runtime.domains import DOMAINS_DIR


# ------------------------------------------------------------------------------------------ yaml schema
def _copy(tmp_path: Path, name: str) -> Path:
    dst = tmp_path / name
    shutil.copytree(DOMAINS_DIR / name, dst)
    return dst

def _edit(folder: Path, fn) -> Path:
    path = folder / "domain.yaml"
    raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    fn(raw)
    path.write_text(yaml.safe_dump(raw, sort_keys=False), encoding="utf-8")
    return path
