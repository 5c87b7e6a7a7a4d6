"""The installed ip-validate --inverse-map on a data-only domain (tyreworld): it prints the derived inverse map as YAML
which, pasted into domain.yaml, loads as a hand-written map that holds on every problem."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from support.configs import REPO_ROOT

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
import yaml
from support.foreign_domains import copy

from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import read_problem_set
from ip_runtime.sim.checks import require_inverse_map

BIN = Path(sys.executable).parent

@pytest.mark.subprocess
def test_inverse_map_command_prints_yaml_that_loads(tmp_path):
    folder = copy(tmp_path, "tyreworld")
    out = subprocess.run([str(BIN / "ip-validate"), "--inverse-map", str(folder)], capture_output=True, text=True,
                         timeout=600, env={**os.environ, "PYTHONPATH": str(REPO_ROOT)})
    assert out.returncode == 0, out.stderr
    assert "inflate: {action: undo-inflate, args: [0]}  # no action undoes it: virtual" in out.stdout
    assert "open: {action: close, args: [0]}  # derived, checked on" in out.stdout
    # pasted into domain.yaml, the map is a hand-written one that loads and holds
    spec = yaml.safe_load((folder / "domain.yaml").read_text())
    spec.update(yaml.safe_load(out.stdout))
    (folder / "domain.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    d = load_domain(folder)
    assert not d.needs_derivation and {e.kind for e in d.inverse_entries.values()} == {"given"}
    for p in read_problem_set(d, folder):
        require_inverse_map(d, p.task(d))
