"""The benchmarks' own code, for the tests that check it or reuse it (benchmarks/ is not a package and is not put on
``sys.path``): ``benchmark("bench_synthetic").campaign``, loaded once from its file. Used by the lm=synthetic,
calibration and study tests (bench_synthetic) and by `support.ipc_data` (ipc_census's plan mutations)."""

from __future__ import annotations

import functools
import importlib.util
import sys
from types import ModuleType

from support.configs import REPO_ROOT

BENCHMARKS = REPO_ROOT / "benchmarks"


@functools.cache
def benchmark(name: str) -> ModuleType:
    """benchmarks/<name>.py as a module (registered under its name, as dataclasses and pickling need)."""
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    assert spec is not None and spec.loader is not None, f"no benchmarks/{name}.py"
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module
