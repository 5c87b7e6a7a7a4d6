"""PDDL domains and problems loaded through the `pddl` parser, grounded into set algebra: the names every
other module imports, gathered from the files that hold them.

A state is a frozenset of ground atoms written canonically as strings, ``"(on b1 b2)"`` (closed world:
an atom not in the set is false). Derived atoms (``:derived``) are part of the state: they are
recomputed after every action and never appear in effects.

**The representation** (what `inverse`, `planner` and the validators build on):

- `Schema` (lifted) keeps the conjunctive part of the precondition as ``pre_pos``/``pre_neg`` literal
  tuples and the unconditional effect as ``add``/``delete``; everything else goes into ``eq`` (top-level
  ``(= ?x ?y)`` / ``(not (= ?x ?y))`` literals), ``pre_rest`` (the non-literal conjuncts as one lifted
  formula of `ip_runtime.sim.logic`, None if none), ``effects`` (`LiftedEffect`: the ``forall``/``when``
  effects flattened into ``(variables, condition, add, delete)``) and ``cost`` (``(increase (total-cost)
  N)``). ``is_strips`` is true when ``eq``, ``pre_rest`` and ``effects`` are empty.
- `GroundAction` keeps ``pre_pos``/``pre_neg`` (atom sets), an optional ground precondition formula
  ``pre`` (a `logic.Cond`; None for a conjunction of literals), ``add``/``delete`` (the unconditional
  effect; universal effects without a condition are folded in here) and ``cond_effects``, a tuple of
  ``(condition, add, delete)`` (condition a `logic.Cond`), plus ``cost`` (None when the domain has no
  action costs). ``effects`` gives ``((None, add, delete), *cond_effects)``: the unconditional one first.
  ``is_strips`` tells whether it is plain STRIPS (``pre`` None and no conditional effect).

The semantic rules (those of Fast Downward, VAL and unified-planning):

- an action is applicable when every positive precondition is in the state, no negative one is, and
  ``pre`` holds (``=`` is object identity; ``forall``/``exists`` range over the typed objects, domain
  constants included);
- applying it evaluates every effect condition in the state *before* the action, then removes the
  deletes of the unconditional and of every triggered effect and adds their adds (delete before add: an
  atom both deleted and added, as in ``(move robot1 room1 room1)``, stays true); then the derived
  predicates are recomputed, stratum by stratum, to a fixpoint;
- a goal holds when every positive goal atom is in the state, no negative one is, and the goal's
  formula (``goal_formula``, None for a conjunction of literals) holds.

Supported PDDL: the classical fragment (:strips, :typing, :negative-preconditions,
:disjunctive-preconditions, :equality, :existential-/:universal-/:quantified-preconditions,
:conditional-effects, :derived-predicates (stratified), :adl, :action-costs), with domain constants and
``either`` types; a requirement that includes others means them all, as the PDDL definition says (``:adl``
includes ``:typing``, ``:equality`` ...: `ip_runtime.sim.parse.IMPLIED`). Numeric fluents (other than
action costs), durative actions and the other temporal, probabilistic or non-deterministic constructs are
refused in one line naming the construct. Quirks of published files that planners accept are accepted with
one warning line per file (`ip_runtime.sim.parse`).

Where each part lives (this module only gathers their public names, which the code base and users
import from here):

- `ip_runtime.sim.atoms`: atoms and states as canonical text;
- `ip_runtime.sim.actions`: `Schema`, `LiftedEffect`, `GroundAction` (the representation above);
- `ip_runtime.sim.parse`: the third-party parser and its workarounds, the only module importing `pddl`;
- `ip_runtime.sim.lifting`: the parser's formulas read into lifted formulas and schema fields;
- `ip_runtime.sim.models`: `DomainModel`, `ProblemModel`;
- `ip_runtime.sim.task`: `Task`, `Axioms`, `Trace`.
"""

from __future__ import annotations

# every name is re-exported (beside __all__, the code base imports Axioms, Trace, LiftedEffect, Literal_,
# read_text ... from here)
from ip_runtime.core.errors import InputError  # noqa: F401
from ip_runtime.sim import logic  # noqa: F401
from ip_runtime.sim.actions import GroundAction, Grounding, LiftedEffect, Literal_, Schema  # noqa: F401
from ip_runtime.sim.atoms import Atom, State, atom, canonical, diff_states, format_state, parse_atom
from ip_runtime.sim.models import DomainModel, ProblemModel, read_text  # noqa: F401
from ip_runtime.sim.parse import SUPPORTED_REQUIREMENTS, log  # noqa: F401
from ip_runtime.sim.task import Axioms, Task, Trace  # noqa: F401

__all__ = [
    "Atom",
    "State",
    "Schema",
    "GroundAction",
    "DomainModel",
    "ProblemModel",
    "Task",
    "atom",
    "parse_atom",
    "canonical",
    "format_state",
    "diff_states",
]
