"""`ip_runtime.sim.model`, the facade over parse, lifting, models and task: it still exports every public name the
single module defined, with the same ``__all__``, and a star import gives them."""

from __future__ import annotations

import pytest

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
