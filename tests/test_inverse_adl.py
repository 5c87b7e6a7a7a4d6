"""The derived inverse map on conditional, universal and derived-predicate domains.

Small domains written for the test show each case: a universal conditional effect undone by a real action
(the briefcase moved back), a conditional effect undone by the action itself (a toggle), a mirrored
virtual inverse (a conditional effect whose condition the result still shows), and the cases without an
inverse (a universal effect whose affected objects are lost, a conditional add whose prior value is lost,
a derived precondition). Then the public IPC domains of `tests/data/ipc` (their SOURCE.md files): the map
is derived without an error, and every entry with an inverse restores states sampled with another seed.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from ip_runtime.domains import _load, load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.generators import problem_files
from ip_runtime.sim.checks import check_inverse_map, sample_states
from ip_runtime.sim.inverse import derive_inverse_map
from ip_runtime.sim.model import ProblemModel, Task

DATA = Path(__file__).resolve().parent / "data" / "ipc"

BRIEFCASE = """
(define (domain briefcase)
  (:requirements :typing :conditional-effects :negative-preconditions)
  (:types place obj)
  (:predicates (at-b ?l - place) (at ?o - obj ?l - place) (in ?o - obj))
  (:action move :parameters (?from ?to - place)
    :precondition (at-b ?from)
    :effect (and (at-b ?to) (not (at-b ?from))
                 (forall (?o - obj) (when (in ?o) (and (at ?o ?to) (not (at ?o ?from)))))))
  (:action put-in :parameters (?o - obj ?l - place)
    :precondition (and (at ?o ?l) (at-b ?l) (not (in ?o))) :effect (in ?o))
  (:action take-out :parameters (?o - obj) :precondition (in ?o) :effect (not (in ?o))))
"""
BRIEFCASE_P = """(define (problem b1) (:domain briefcase) (:objects home office park - place paper pen - obj)
  (:init (at-b home) (at paper home) (at pen office)) (:goal (and (at paper office) (at pen home))))"""

WORKSHOP = """
(define (domain workshop)
  (:requirements :typing :conditional-effects :negative-preconditions)
  (:types lamp cell)
  (:predicates (on ?l - lamp) (dirty ?c - cell) (cold ?c - cell) (hot ?c - cell) (fragile ?c - cell)
               (cracked ?c - cell))
  (:action toggle :parameters (?l - lamp) :precondition (and)
    :effect (and (when (on ?l) (not (on ?l))) (when (not (on ?l)) (on ?l))))
  (:action soil :parameters (?c - cell) :precondition (not (dirty ?c)) :effect (dirty ?c))
  (:action clean-all :parameters ()
    :precondition (exists (?c - cell) (dirty ?c))
    :effect (forall (?c - cell) (when (dirty ?c) (not (dirty ?c)))))
  (:action heat :parameters (?c - cell)
    :precondition (and (cold ?c) (not (cracked ?c)))
    :effect (and (not (cold ?c)) (hot ?c) (when (fragile ?c) (cracked ?c))))
  (:action heat-roughly :parameters (?c - cell)
    :precondition (cold ?c)
    :effect (and (not (cold ?c)) (hot ?c) (when (fragile ?c) (cracked ?c))))
  (:action cool :parameters (?c - cell) :precondition (hot ?c) :effect (and (cold ?c) (not (hot ?c)))))
"""
WORKSHOP_P = """(define (problem w1) (:domain workshop) (:objects l1 l2 - lamp c1 c2 c3 - cell)
  (:init (on l1) (dirty c1) (cold c1) (cold c2) (cold c3) (fragile c2)) (:goal (and (hot c1) (not (on l1)))))"""

LIT = """
(define (domain lit)
  (:requirements :typing :negative-preconditions :derived-predicates :existential-preconditions)
  (:types lamp room)
  (:predicates (in ?l - lamp ?r - room) (on ?l - lamp) (lit ?r - room) (painted ?r - room))
  (:derived (lit ?r - room) (exists (?l - lamp) (and (in ?l ?r) (on ?l))))
  (:action switch-on :parameters (?l - lamp) :precondition (not (on ?l)) :effect (on ?l))
  (:action switch-off :parameters (?l - lamp) :precondition (on ?l) :effect (not (on ?l)))
  (:action paint :parameters (?r - room) :precondition (and (lit ?r) (not (painted ?r))) :effect (painted ?r))
  (:action air :parameters (?r - room) :precondition (lit ?r)
    :effect (forall (?l - lamp) (when (in ?l ?r) (not (on ?l))))))
"""
LIT_P = """(define (problem d1) (:domain lit) (:objects a b c - lamp k h - room)
  (:init (in a k) (in c k) (in b h)) (:goal (and (painted k) (painted h))))"""


def domain(tmp_path: Path, name: str, pddl: str, problem: str):
    folder = tmp_path / name
    folder.mkdir()
    (folder / "domain.pddl").write_text(pddl)
    (folder / "domain.yaml").write_text(f"name: {name}\n")
    (folder / "p01.pddl").write_text(problem)
    _load.cache_clear()
    d = load_domain(folder)
    task = d.task(ProblemModel.load(folder / "p01.pddl"))  # derives the map
    return d, task


def kinds(d):
    return {n: (e.kind, e.action, e.args) for n, e in d.inverse_entries.items()}


def holds(d, task: Task, seed: int = 7) -> None:
    assert check_inverse_map(d, task, sample_states(task, walks=20, length=30, seed=seed)) == []


def test_a_universal_conditional_effect_undone_by_a_real_action(tmp_path):
    d, task = domain(tmp_path, "briefcase", BRIEFCASE, BRIEFCASE_P)
    k = kinds(d)
    assert k["move"] == ("derived", "move", (1, 0))  # moving back brings the contents back
    assert k["put-in"] == ("derived", "take-out", (0,))
    assert k["take-out"][0] == "virtual"  # put-in needs the place, which take-out does not name
    assert all(e.checked > 0 for e in d.inverse_entries.values())
    holds(d, task)
    inv = d.inverse(task.parse_action("(move home office)"), task)
    assert str(inv) == "(move office home)"


def test_conditional_effects_mirrored_and_the_cases_without_inverse(tmp_path):
    d, task = domain(tmp_path, "workshop", WORKSHOP, WORKSHOP_P)
    k = kinds(d)
    assert k["toggle"] == ("derived", "toggle", (0,))
    assert k["soil"][0] == "virtual" and k["cool"][0] == "virtual"
    # heat requires (not (cracked ?c)): whether it cracked is read back from the result, so the mirrored
    # virtual inverse (when (and (fragile ?c) (cracked ?c)) (not (cracked ?c))) is exact
    assert k["heat"] == ("virtual", "undo-heat", (0,))
    undo = d.virtual["undo-heat"]
    (eff,) = undo.effects
    assert eff.delete == (("cracked", ("?c",)),) and eff.condition == (
        "and", (("atom", "fragile", ("?c",)), ("atom", "cracked", ("?c",))))
    assert d.inverse_entries["heat"].checked > 0
    # heat-roughly does not: a fragile cell cracked before and one cracked by it end in the same state
    why = d.no_inverse("heat-roughly")
    assert why.startswith("heat-roughly's effect when (fragile ?c) adds (cracked ?c) without requiring it false")
    assert "not injective: (heat-roughly c2) takes two sampled states, differing in (cracked c2)" in why
    # clean-all: which cells were dirty is lost
    why = d.no_inverse("clean-all")
    assert why.startswith("clean-all's effect forall (?c - cell) when (dirty ?c): for which ?c it held before "
                          "cannot be read from the state after it")
    assert "not injective" in why
    holds(d, task)
    # the virtual inverses of conditional effects are applied in their PDDL semantics
    before = frozenset({"(cold c2)", "(fragile c2)"})
    a = task.parse_action("(heat c2)")
    after = a.apply(before)
    assert "(cracked c2)" in after and d.inverse(a, task).apply(after) == before


def test_derived_predicates(tmp_path):
    d, task = domain(tmp_path, "lit", LIT, LIT_P)
    k = kinds(d)
    assert k["switch-on"] == ("derived", "switch-off", (0,)) and k["switch-off"] == ("derived", "switch-on", (0,))
    assert k["paint"] == ("virtual", "undo-paint", (0,))
    # air switches off the room's lamps: which of them were on is lost (the room is lit by either)
    why = d.no_inverse("air")
    assert why.startswith("air's effect forall (?l - lamp) when (in ?l ?r) deletes (on ?l) without requiring it")
    assert "not injective: (air k) takes two sampled states, differing in (on " in why
    holds(d, task)


def test_inverse_map_output_of_a_conditional_virtual_inverse_loads_back(tmp_path, capsys):
    from ip_runtime.cli.validate import main

    domain(tmp_path, "workshop", WORKSHOP, WORKSHOP_P)
    folder = tmp_path / "workshop"
    assert main(["--inverse-map", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "  heat: {action: undo-heat, args: [0]}  # no action undoes it: virtual, checked on" in out
    assert '  clean-all: {none: "clean-all\'s effect forall (?c - cell) when (dirty ?c): for which ?c' in out
    assert '    pddl: "(:action undo-heat :parameters (?c - cell) :precondition (and (hot ?c) (not (cold ?c)))' \
        ' :effect (and (cold ?c) (not (hot ?c)) (when (and (fragile ?c) (cracked ?c)) (not (cracked ?c)))))"' in out
    spec = yaml.safe_load((folder / "domain.yaml").read_text())
    spec.update(yaml.safe_load(out))
    (folder / "domain.yaml").write_text(yaml.safe_dump(spec, sort_keys=False))
    _load.cache_clear()
    d = load_domain(folder)
    assert not d.needs_derivation and d.virtual["undo-heat"].effects and d.virtual["undo-heat"].virtual
    task = d.task(ProblemModel.load(folder / "p01.pddl"))
    holds(d, task, seed=11)
    from ip_runtime.sim.checks import require_inverse_map

    require_inverse_map(d, task)  # the hand-written (pasted) map holds: no error


@pytest.mark.parametrize("text, msg", [
    ("(:action undo-x :parameters (?c - cell) :precondition (and) :effect (hot ?c))", "the action is named 'undo-x', expected 'undo-y'"),
    ("(undo-y)", "expected '(:action undo-y"),
    ("(:action undo-y :parameters (?c - cell) :precondition (and) :effect (hot ?c)", "PDDL syntax error"),
    ("(:action undo-y :parameters (?c - cell) :precondition (and) :effect (warm ?c))", "warm"),
])
def test_a_bad_virtual_pddl_is_one_line_naming_the_key(tmp_path, text, msg):
    domain(tmp_path, "workshop", WORKSHOP, WORKSHOP_P)
    folder = tmp_path / "workshop"
    (folder / "domain.yaml").write_text(yaml.safe_dump({"name": "workshop", "virtual_actions": {"undo-y": {"pddl": text}}}))
    _load.cache_clear()
    with pytest.raises(InputError) as ei:
        load_domain(folder)
    m = str(ei.value)
    assert "\n" not in m and "virtual_actions.undo-y" in m and str(folder / "domain.yaml") in m and msg in m, m


# ------------------------------------------------------------------------------------ public IPC data
def _ipc_folders() -> list[Path]:
    return sorted(p for p in DATA.iterdir() if (p / "domain.pddl").exists())


@pytest.mark.parametrize("folder", _ipc_folders(), ids=lambda p: p.name)
def test_every_shipped_ipc_domain_gets_a_map_that_holds(folder):
    _load.cache_clear()
    try:
        d = load_domain(folder)
        files = problem_files(folder)
        tasks = [d.task(ProblemModel.load(f), derive=False) for f in files[:2]]
    except InputError as exc:  # a file the reader refuses (issue 17 item 1, other work): one line, no map
        assert "\n" not in str(exc) and str(folder) in str(exc)
        return
    if d.model.derived:  # recomputing derived atoms is slow there: fewer states, no further rounds
        entries, built = derive_inverse_map(d.model, [(t, sample_states(t, walks=2, length=10)) for t in tasks],
                                            virtual=d.virtual)
        d.virtual.update(built)
        d.inverse_entries = entries
        states = sample_states(tasks[0], walks=2, length=10, seed=3)
    else:
        entries = d.derive_inverses(tasks, force=True)
        states = sample_states(tasks[0], walks=10, length=20, seed=3)
    assert set(entries) == set(d.model.schemas)
    for name, e in entries.items():
        assert e.kind in ("derived", "virtual", "none", "given"), name
        if e.kind == "none":
            assert e.reason and "\n" not in e.reason and len(e.reason) < 600
    task = Task(d.model, tasks[0].problem, d.virtual.values())
    assert check_inverse_map(d, task, states) == []


def test_maintenance_has_no_inverse_for_its_universal_effect():
    _load.cache_clear()
    d = load_domain(DATA / "maintenance")
    d.task(ProblemModel.load(DATA / "maintenance" / "instance-1.pddl"))
    why = d.no_inverse("workat")
    assert why.startswith("workat's effect forall (?plane - plane) when (at ?plane ?day ?airport) adds (done ?plane)"
                          " without requiring it false: whether it held before is lost")


# ------------------------------------------------------------------------------------------ episode
def test_an_episode_on_a_conditional_domain_uses_the_mirrored_inverse_and_falls_back(tmp_path, composed, oracle_for):
    """The scripted model (the oracle of tests/support/scripted.py) plays inverse_prompt on the workshop: heat
    is checked with its conditional virtual inverse, clean-all (no inverse) by the state check alone."""
    from ip_runtime.planning.generators import read_problem_set
    from ip_runtime.records.episode import read_jsonl
    from ip_runtime.run.job import run
    from support.scripted import scripted_lm

    problem = WORKSHOP_P.replace("(:goal (and (hot c1) (not (on l1))))",
                                 "(:goal (and (hot c2) (not (dirty c1)) (not (on l1))))")
    assert problem != WORKSHOP_P
    d, _ = domain(tmp_path, "workshop", WORKSHOP, problem)
    folder = tmp_path / "workshop"
    problems = read_problem_set(d, folder)
    oracle = oracle_for(d, problems)
    cfg = composed([f"domain.path={folder}", f"problems={folder}", "method=inverse_prompt", "progress=false",
                    f"run_dir={tmp_path / 'run'}", "cache=false"])
    run(cfg, lm_factory=lambda writer: scripted_lm(oracle, writer)[0])
    (rec,) = list(read_jsonl(tmp_path / "run" / "episodes.jsonl"))
    assert rec["error"] is None and rec["success"] is True, rec["error"]
    by_name = {s["action"].strip("()").split()[0]: s for s in rec["steps"]}
    heat, clean = by_name["heat"], by_name["clean-all"]
    assert heat["inverse_action"] == "(undo-heat c2)" and heat["difference"] == [] and heat["fallback"] is None
    assert "(cracked c2)" not in heat["inverted_state"] and "(cracked c2)" in heat["claimed_state"]
    assert clean["fallback"] == "state_check" and clean["no_inverse"] == d.no_inverse("clean-all")
    assert clean["inverse_action"] is None and clean["verdict"] is True and clean["applicable"] is True


def test_the_prompt_describes_conditional_effects_and_derived_predicates(tmp_path):
    from pipelines.program import describe_domain

    d, _ = domain(tmp_path, "workshop", WORKSHOP, WORKSHOP_P)
    text = describe_domain(d)
    assert ("(clean-all): needs (exists (?c - cell) (dirty ?c)); adds nothing; deletes nothing; for every ?c - cell "
            "when (dirty ?c) holds before: adds nothing; deletes (dirty ?c)") in text.splitlines()
    assert ("(heat ?c): needs (cold ?c) (not (cracked ?c)); adds (hot ?c); deletes (cold ?c); when (fragile ?c) "
            "holds before: adds (cracked ?c); deletes nothing") in text.splitlines()
    assert "(cool ?c): needs (hot ?c); adds (cold ?c); deletes (hot ?c)" in text.splitlines()  # STRIPS as before
    d2, _ = domain(tmp_path, "lit", LIT, LIT_P)
    assert ("(lit ?r) is derived: after every action it holds exactly when (exists (?l - lamp) (and (in ?l ?r) "
            "(on ?l)))") in describe_domain(d2).splitlines()
