"""Config hashes of 800 configurations (method x domain x LM x variant) are byte-identical to those an older version
recorded (tests/data/config_hashes_1991b99.json), so its run directories still resume."""

from __future__ import annotations

from support.configs import TESTS_DIR
import json
import os
os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.domains import load_domain
from ip_runtime.run.job import config_hash, settings_from
import pytest


GOLDEN = json.loads((TESTS_DIR / "data" / "config_hashes_1991b99.json").read_text())

@pytest.mark.slow
def test_every_config_hash_of_1991b99_is_unchanged(composed):
    assert len(GOLDEN) == 800
    changed = {}
    for overrides, old in GOLDEN.items():
        s = settings_from(composed(overrides.split()))
        new = config_hash(s, load_domain(s.domain.path or s.domain.name).spec.version)
        if new != old:
            changed[overrides] = (old, new)
    assert not changed, f"{len(changed)} of 800 hashes changed, e.g. {next(iter(changed.items()))}"
