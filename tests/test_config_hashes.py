"""Config hashes are byte-identical to those main 1991b99 (before the house moved the modules, the job engine,
the proposers, and the new method, LM and synthetic keys) gave: every shipped method of that day x domain x
LM entry x four variants (defaults; runtime=pybullet execute=true; schedule=gemini; translate=false
max_refinements=3 seed=7), 800 configurations. `tests/data/config_hashes_1991b99.json` was printed by that
checkout's own `settings_from` and `config_hash` (ip_runtime.runner), so a run directory of that day resumes."""

from __future__ import annotations

import json
import os
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

from ip_runtime.domains import load_domain
from ip_runtime.run.job import config_hash, settings_from

GOLDEN = json.loads((Path(__file__).resolve().parent / "data" / "config_hashes_1991b99.json").read_text())


def test_every_config_hash_of_1991b99_is_unchanged(composed):
    assert len(GOLDEN) == 800
    changed = {}
    for overrides, old in GOLDEN.items():
        s = settings_from(composed(overrides.split()))
        new = config_hash(s, load_domain(s.domain.path or s.domain.name).spec.version)
        if new != old:
            changed[overrides] = (old, new)
    assert not changed, f"{len(changed)} of 800 hashes changed, e.g. {next(iter(changed.items()))}"
