"""Fixtures shared by the test modules; their implementation is in tests/support/ (importable by helpers
that run at collection time, e.g. ``@pytest.mark.parametrize("method", METHODS)``, and by benchmarks).

- ``composed``: `support.configs.composed`, a config of conf/ composed with overrides, Hydra's global state
  cleared before and after;
- ``methods``: every method shipped in conf/method/ (`support.configs.METHODS`);
- ``oracle_for``: `support.scripted.oracle_for`, the simulator's answers to every step for given problems;
- ``up_env``: unified-planning's environment, set up once (no credits banner, PDDL's naming rules).

A fixture is named as the support function it hands out, so a test body reads the same either way.

Every test runs offline: litellm reads its bundled cost map, never the network.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Callable

import pytest

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

# tests/ is on sys.path already (pytest's rootdir insertion: `support`, `sim_helpers` …); benchmarks/ for the
# few test helpers that reuse a benchmark's code (ipc_data: the census's plan mutations). The fixtures import
# their support when first used, so a module that needs none of it (the simulator's tests) loads no DSPy.
sys.path.append(str(Path(__file__).resolve().parents[1] / "benchmarks"))


@pytest.fixture
def composed() -> Callable[..., Any]:
    """``composed(overrides, name="config", hydra=False)``: a composed config of conf/."""
    from support.configs import composed

    return composed


@pytest.fixture
def methods() -> list[str]:
    from support.configs import METHODS

    return list(METHODS)


@pytest.fixture
def oracle_for() -> Callable[..., Any]:
    """``oracle_for(domain, problems)``: the simulator-backed answers for these problems."""
    from support.scripted import oracle_for

    return oracle_for


@pytest.fixture(scope="session")
def up_env() -> Any:
    from support.planning import up_env

    return up_env()
