"""The shape of the code base: layers, no import cycles, no private names across modules, old paths kept.

`lint-imports` (run by .ci/run) checks the layers contract of pyproject.toml; these tests check what it
does not: every import statement (function-level ones included) forms no cycle between modules, no module
imports a name starting with `_` from another, one module computes the repository root, and every module
path that moved still imports as the module it became.
"""

from __future__ import annotations

import ast
import importlib
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ip_runtime", "pipelines", "signatures")


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            name = ".".join(path.relative_to(ROOT).with_suffix("").parts)
            out[name.removesuffix(".__init__")] = path
    return out


def _imports(mods: dict[str, Path]) -> tuple[dict[str, set[str]], list[tuple[str, str, str]]]:
    """Module -> the project modules it imports (every statement), and (importer, module, name) of
    private names imported from another module."""
    edges: dict[str, set[str]] = {m: set() for m in mods}
    private = []

    def owner(name: str) -> str:
        while name not in mods and "." in name:
            name = name.rsplit(".", 1)[0]
        return name

    for m, path in mods.items():
        pkg = m if path.name == "__init__.py" else m.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] in PACKAGES:
                        edges[m].add(owner(a.name))
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = pkg.split(".")[: len(pkg.split(".")) - (node.level - 1)]
                    name = ".".join(base + ([node.module] if node.module else []))
                else:
                    name = node.module or ""
                if name.split(".")[0] not in PACKAGES:
                    continue
                for a in node.names:
                    full = f"{name}.{a.name}"
                    target = full if full in mods else owner(name)
                    edges[m].add(target)
                    if a.name.startswith("_") and not a.name.startswith("__") and target != m:
                        private.append((m, target, a.name))
        edges[m].discard(m)
    return edges, private


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []
    counter = [0]
    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on.discard(w)
                scc.append(w)
                if w == v:
                    break
            if len(scc) > 1:
                found.append(sorted(scc))

    for v in edges:
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles_and_no_private_names_across_modules():
    mods = _modules()
    edges, private = _imports(mods)
    assert len(mods) > 80 and sum(map(len, edges.values())) > 250  # the walk saw the code base
    assert _cycles(edges) == []
    assert private == []


def test_the_cycle_check_can_fail():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(edges) == [["a", "b", "c"]]


def test_one_place_computes_the_repository_root():
    hits = []
    for m, path in _modules().items():
        text = path.read_text(encoding="utf-8")
        if re.search(r"__file__\)\.resolve\(\)\.(parents\[|parent\.parent)", text):
            hits.append(m)
    assert hits == ["ip_runtime.core.paths"]


def test_every_moved_path_is_the_module_it_became():
    from ip_runtime.compat import MOVED

    assert len(MOVED) >= 18
    for old, new in MOVED.items():
        assert importlib.import_module(old) is importlib.import_module(new), old
    # the forms users write
    from ip_runtime.runner import RunConfig, config_hash  # noqa: F401
    from ip_runtime.generators import generate  # noqa: F401
    from ip_runtime import planner

    assert planner.optimal_plan is importlib.import_module("ip_runtime.planning.planner").optimal_plan
    from ip_runtime.records import EpisodeRecord
    from ip_runtime.validation import validate_plan  # noqa: F401
    from ip_runtime.report import load_record_set  # noqa: F401

    assert EpisodeRecord is importlib.import_module("ip_runtime.records.episode").EpisodeRecord


def test_every_public_name_an_old_module_defined_is_still_there():
    """The functions, classes and constants each module defined at 1991b99 (before the re-layout; listed
    by its source's top level in tests/data/public_names_1991b99.json) import from the same path today."""
    names = json.loads((ROOT / "tests" / "data" / "public_names_1991b99.json").read_text())
    assert len(names) >= 30 and sum(map(len, names.values())) >= 250
    missing = {mod: [n for n in want if not hasattr(importlib.import_module(mod), n)] for mod, want in names.items()}
    assert {m: v for m, v in missing.items() if v} == {}


def test_an_old_path_in_a_new_process_and_a_hydra_target():
    """A fresh interpreter (no module imported before) resolves old paths, as a saved config's `_target_`."""
    code = ("import hydra.utils as h; f = h.get_method('ip_runtime.runner.config_hash'); "
            "import ip_runtime.run.job as j; assert f is j.config_hash; "
            "import ip_runtime.sim.demos as d, ip_runtime.planning.demos as e; assert d is e; print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-2000:]


@pytest.mark.skipif(shutil.which("lint-imports", path=str(Path(sys.executable).parent)) is None,
                    reason="import-linter is not installed (pip install -e '.[test]')")
def test_layers_contract_is_kept():
    exe = str(Path(sys.executable).parent / "lint-imports")
    out = subprocess.run([exe], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert out.returncode == 0, out.stdout[-3000:]
    assert "3 kept, 0 broken" in out.stdout
