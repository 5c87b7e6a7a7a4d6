"""The PDDL layer's seams (issue 21, item 5): `ip_runtime.sim.model` keeps every public name it had before
it was cut into parse / lifting / models / task, and the third-party parser is imported by one file only."""

from __future__ import annotations

import ast
import logging
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# every public name `ip_runtime.sim.model` defined before the split (its own classes, functions and tables;
# the names it had only imported, stdlib and `pddl`, are not part of it)
PUBLIC_BEFORE = [
    "Atom", "State", "Literal_", "LiftedEffect", "Schema", "GroundAction", "DomainModel", "ProblemModel",
    "Task", "Axioms", "Trace", "atom", "parse_atom", "canonical", "format_state", "diff_states", "read_text",
    "SUPPORTED_REQUIREMENTS", "log", "logic", "InputError",
]


@pytest.mark.parametrize("name", PUBLIC_BEFORE)
def test_the_facade_still_exports(name):
    from ip_runtime.sim import model

    assert hasattr(model, name), name


def test_all_is_unchanged():
    from ip_runtime.sim import model

    assert model.__all__ == ["Atom", "State", "Schema", "GroundAction", "DomainModel", "ProblemModel", "Task",
                             "atom", "parse_atom", "canonical", "format_state", "diff_states"]
    namespace: dict = {}
    exec("from ip_runtime.sim.model import *", namespace)  # the star import users write
    assert set(model.__all__) <= set(namespace)


def _imports_pddl(path: Path) -> bool:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):  # function-level imports included
        if isinstance(node, ast.Import) and any(a.name.split(".")[0] == "pddl" for a in node.names):
            return True
        if isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").split(".")[0] == "pddl":
            return True
    return False


def test_only_the_parse_module_imports_pddl():
    files = [p for d in ("ip_runtime", "pipelines", "signatures") for p in sorted((ROOT / d).rglob("*.py"))]
    assert files
    importers = sorted(str(p.relative_to(ROOT)) for p in files if _imports_pddl(p))
    assert importers == ["ip_runtime/sim/parse.py"]


def test_quirk_warnings_keep_their_logger_name(caplog):
    """Scripts silence the quirk warnings by the logger name they had (benchmarks/bench_sim.py)."""
    from ip_runtime.sim.model import DomainModel

    text = ("(define (domain layout-quirk) (:predicates (p ?x)) "
            "(:action a :parameters (?x) :precondition (or (p ?x) (not (p ?x))) :effect (p ?x)))")
    with caplog.at_level(logging.WARNING):
        DomainModel.parse(text, source="layout-quirk.pddl")
    names = {r.name for r in caplog.records if "layout-quirk.pddl" in r.getMessage()}
    assert names == {"ip_runtime.sim.model"}
