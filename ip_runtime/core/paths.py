"""Where the project's own files are: the one place that computes the repository root.

Everything under the root that the code reads (``conf/``, ``domains/``) is named here, so a moved module
never has to count ``parent`` steps again.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["REPO_ROOT", "CONF_DIR", "DOMAINS_DIR"]

#: The checkout (or installed tree) that holds ``conf/``, ``domains/`` and the packages.
REPO_ROOT = Path(__file__).resolve().parents[2]
CONF_DIR = REPO_ROOT / "conf"
DOMAINS_DIR = REPO_ROOT / "domains"
