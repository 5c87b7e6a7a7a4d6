"""`ip_runtime.compat`: every old module path in `MOVED` imports as the module it names (in this process, in a fresh one
and as a Hydra ``_target_``), and every public name the old modules defined (listed in
tests/data/public_names_1991b99.json) still imports from its old path."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import pytest
from support.configs import REPO_ROOT as ROOT


def test_every_moved_path_is_the_module_it_became():
    from ip_runtime.compat import MOVED

    assert len(MOVED) >= 18
    for old, new in MOVED.items():
        assert importlib.import_module(old) is importlib.import_module(new), old
    # the forms users write
    from ip_runtime.generators import generate  # noqa: F401
    from ip_runtime.runner import RunConfig, config_hash  # noqa: F401

    from ip_runtime import planner

    assert planner.optimal_plan is importlib.import_module("ip_runtime.planning.planner").optimal_plan
    from ip_runtime.records import EpisodeRecord
    from ip_runtime.report import load_record_set  # noqa: F401
    from ip_runtime.validation import validate_plan  # noqa: F401

    assert EpisodeRecord is importlib.import_module("ip_runtime.records.episode").EpisodeRecord

def test_every_public_name_an_old_module_defined_is_still_there():
    """The functions, classes and constants each module defined at 1991b99 (before the re-layout; listed
    by its source's top level in tests/data/public_names_1991b99.json) import from the same path today."""
    names = json.loads((ROOT / "tests" / "data" / "public_names_1991b99.json").read_text())
    assert len(names) >= 30 and sum(map(len, names.values())) >= 250
    missing = {mod: [n for n in want if not hasattr(importlib.import_module(mod), n)] for mod, want in names.items()}
    assert {m: v for m, v in missing.items() if v} == {}

@pytest.mark.subprocess
def test_an_old_path_in_a_new_process_and_a_hydra_target():
    """A fresh interpreter (no module imported before) resolves old paths, as a saved config's `_target_`."""
    code = ("import hydra.utils as h; f = h.get_method('ip_runtime.runner.config_hash'); "
            "import ip_runtime.run.job as j; assert f is j.config_hash; "
            "import ip_runtime.sim.demos as d, ip_runtime.planning.demos as e; assert d is e; print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]
