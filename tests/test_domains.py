"""The domain files: PDDL read by two independent parsers, the domain.yaml schema, the inverse map."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml
from sim_helpers import DOMAINS, up_problem

from ip_runtime.domains import DOMAINS_DIR, load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.validation.external import check_rules
from ip_runtime.planning.generators import generate
from ip_runtime.sim.checks import check_inverse_map, sample_states


@pytest.mark.parametrize("name", DOMAINS)
def test_pddl_parses_with_pddl_library(name):
    from pddl import parse_domain

    d = parse_domain(DOMAINS_DIR / name / "domain.pddl")
    ours = load_domain(name).model
    assert str(d.name) == name
    assert sorted(str(a.name) for a in d.actions) == sorted(ours.schemas)
    for a in d.actions:
        assert len(a.parameters) == ours.schemas[str(a.name)].arity


@pytest.mark.parametrize("name", DOMAINS)
def test_pddl_parses_with_unified_planning(name, up_env):
    from unified_planning.io import PDDLReader

    domain = load_domain(name)
    dom_only = PDDLReader().parse_problem(str(domain.pddl_path))
    ours = domain.model
    assert sorted(a.name for a in dom_only.actions) == sorted(ours.schemas)
    for a in dom_only.actions:
        assert len(a.parameters) == ours.schemas[a.name].arity
    # with a generated problem (cooking: negative preconditions and goals)
    p = generate(domain, 3, 1, seed=0)[0]
    prob = up_problem(domain, p.pddl)
    assert len(prob.goals) >= 1
    if name == "cooking":
        assert prob.kind.has_negative_conditions()


# ------------------------------------------------------------------------------------------ yaml schema
def _copy(tmp_path: Path, name: str) -> Path:
    dst = tmp_path / name
    shutil.copytree(DOMAINS_DIR / name, dst)
    return dst


def _edit(folder: Path, fn) -> Path:
    path = folder / "domain.yaml"
    raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    fn(raw)
    path.write_text(yaml.safe_dump(raw, sort_keys=False), encoding="utf-8")
    return path


def test_tmp_copy_loads(tmp_path):
    d = load_domain(_copy(tmp_path, "ballmoving"))
    assert d.name == "ballmoving" and d.spec.feedback


def test_mistyped_key_names_file_and_key(tmp_path):
    def typo(raw):
        raw["objects"]["ball"]["prefx"] = raw["objects"]["ball"].pop("prefix")

    path = _edit(_copy(tmp_path, "ballmoving"), typo)
    with pytest.raises(InputError) as ei:
        load_domain(path)
    msg = str(ei.value)
    assert str(path) in msg and "prefx" in msg and "unknown key" in msg


def test_mistyped_top_level_key(tmp_path):
    path = _edit(_copy(tmp_path, "cooking"), lambda raw: raw.__setitem__("feedbak", raw.pop("feedback")))
    with pytest.raises(InputError, match="feedbak: unknown key") as ei:
        load_domain(path.parent)
    assert str(path) in str(ei.value)


def test_missing_key_names_file_and_key(tmp_path):
    # only `name` is required now (everything else has a default): a spec without it names the key
    path = _edit(_copy(tmp_path, "blocksworld"), lambda raw: raw.pop("name"))
    with pytest.raises(InputError) as ei:
        load_domain(path)
    msg = str(ei.value)
    assert str(path) in msg and "name: missing key" in msg


def test_missing_nested_key(tmp_path):
    path = _edit(_copy(tmp_path, "blocksworld"), lambda raw: raw["feedback"][0].pop("message"))
    with pytest.raises(InputError, match=r"feedback\.0\.message: missing key"):
        load_domain(path)


def test_bad_feedback_rule_is_reported_with_the_file(tmp_path):
    def bad(raw):
        raw["feedback"][0]["when"] = "(on-table ?held)"

    path = _edit(_copy(tmp_path, "blocksworld"), bad)
    with pytest.raises(InputError, match=r"feedback\[0\]\.when: .* not a precondition of pickup") as ei:
        check_rules(load_domain(path))
    assert str(path) in str(ei.value)

    def bad_field(raw):
        raw["goal_feedback"][0]["message"] = "{y} is wrong"

    path = _edit(_copy(tmp_path / "b", "blocksworld"), bad_field)
    with pytest.raises(InputError, match=r"goal_feedback\[0\]\.message: unknown field \{y\}"):
        check_rules(load_domain(path))


@pytest.mark.parametrize("name", DOMAINS)
def test_shipped_feedback_rules_are_well_formed(name):
    check_rules(load_domain(name))


# ------------------------------------------------------------------------------------------ inverse map
@pytest.mark.parametrize("name", DOMAINS)
def test_inverse_map_restores_every_sampled_state(name):
    domain = load_domain(name)
    total = 0
    for problem in generate(domain, 3, 2, seed=3):
        task = problem.task(domain)
        states = sample_states(task, walks=10, length=25, seed=1)
        assert states[0] == task.init and len(states) == len(set(states)) > 20
        assert check_inverse_map(domain, task, states) == []
        total += len(states)
    assert total > 40


def test_sample_states_is_deterministic():
    domain = load_domain("blocksworld")
    task = generate(domain, 4, 1, seed=0)[0].task(domain)
    assert sample_states(task, 5, 20, seed=2) == sample_states(task, 5, 20, seed=2)
    assert sample_states(task, 5, 20, seed=2) != sample_states(task, 5, 20, seed=3)


def test_a_wrong_inverse_map_is_caught(tmp_path):
    path = _edit(_copy(tmp_path, "blocksworld"), lambda raw: raw["inverse"]["stack"].__setitem__("args", [1, 0]))
    domain = load_domain(path)
    task = generate(domain, 3, 1, seed=0)[0].task(domain)
    bad = check_inverse_map(domain, task, sample_states(task, 10, 25, seed=1))
    assert bad and all(v.startswith("(stack ") for v in bad)
    assert "then (unstack" in bad[0]


def test_cooking_irreversible_pick_needs_its_virtual_inverse(tmp_path):
    path = _edit(_copy(tmp_path, "cooking"), lambda raw: raw["inverse"].__setitem__("pick", {"action": "putdown", "args": [0]}))
    domain = load_domain(path)
    task = generate(domain, 3, 1, seed=0)[0].task(domain)
    bad = check_inverse_map(domain, task, sample_states(task, 5, 10, seed=0))
    assert bad and "state not restored" in bad[0] and "picked" in bad[0]
