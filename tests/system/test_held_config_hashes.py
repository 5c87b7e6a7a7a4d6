"""Config hashes of 800 configurations (method x domain x LM x variant) are byte-identical to those an older version
recorded (tests/data/config_hashes_1991b99.json), so its run directories still resume. The 800 are checked in eight
slices of 100 (in file order), so that parallel workers share them."""

from __future__ import annotations

import json

import pytest
from support.configs import TESTS_DIR

from ip_runtime.domains import load_domain
from ip_runtime.run.job import config_hash, settings_from

GOLDEN = json.loads((TESTS_DIR / "data" / "config_hashes_1991b99.json").read_text())
SLICES = 8


def test_the_held_hashes_are_the_800_configurations():
    assert len(GOLDEN) == 800


@pytest.mark.slow
@pytest.mark.parametrize("part", range(SLICES))
def test_every_config_hash_of_1991b99_is_unchanged(composed, part):
    items = list(GOLDEN.items())
    size = len(items) // SLICES
    mine = items[part * size:(part + 1) * size] if part < SLICES - 1 else items[part * size:]
    assert mine
    changed = {}
    for overrides, old in mine:
        s = settings_from(composed(overrides.split()))
        new = config_hash(s, load_domain(s.domain.path or s.domain.name).spec.version)
        if new != old:
            changed[overrides] = (old, new)
    assert not changed, f"{len(changed)} of {len(mine)} hashes changed, e.g. {next(iter(changed.items()))}"
