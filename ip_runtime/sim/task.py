"""A domain with a problem: `Task` grounds, checks and applies actions and judges goals; `Axioms` are its
ground derived predicates; `Trace` is what simulating a plan found. The one plan-simulation routine
(`Task.simulate`) is here: the scorer, the external validator, ``ip-validate`` and the runtimes all go
through it.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from itertools import product
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

from ip_runtime.core.errors import InputError
from ip_runtime.sim import logic
from ip_runtime.sim.actions import GroundAction, Schema
from ip_runtime.sim.atoms import Atom, State, atom, parse_atom
from ip_runtime.sim.models import DomainModel, ProblemModel

__all__ = ["Task", "Axioms", "Trace"]


class Axioms:
    """The ground derived predicates of a task, stratified; `closure` recomputes them for a state."""

    def __init__(self, strata: list[list[tuple[Atom, Any]]], heads: frozenset[Atom]) -> None:
        self.strata = strata  # per stratum: (head atom, ground body)
        self.heads = heads  # every ground derived atom

    def closure(self, state: Iterable[Atom]) -> State:
        """``state`` without its derived atoms, then every derived atom whose rule holds, stratum by
        stratum, each to a fixpoint."""
        s = set(state)
        s -= self.heads
        for rules in self.strata:
            pending = list(rules)
            while pending:
                rest = []
                for head, body in pending:
                    if head in s:
                        continue
                    if logic.holds(body, s):
                        s.add(head)
                    else:
                        rest.append((head, body))
                if len(rest) == len(pending):
                    break
                pending = rest
        return frozenset(s)


class Task:
    """A domain with a problem: grounding, checking and applying actions, goals."""

    def __init__(self, domain: DomainModel, problem: ProblemModel, virtual: Iterable[Schema] = ()) -> None:
        if problem.domain_name != domain.name:
            raise InputError(
                f"problem is for domain {problem.domain_name!r}, but the domain file defines {domain.name!r}",
                source=problem.source,
            )
        self.domain = domain
        self.problem = problem
        self.virtual = {s.name: s for s in virtual}
        self.objects: dict[str, str] = {**domain.constants, **problem.objects}
        self._pools: dict[str, list[str]] = {}
        for c in domain.implicit_constants:
            if c not in problem.objects:
                raise InputError(f"the domain names {c!r}, which neither the domain's :constants nor the problem's "
                                 f":objects declare", source=problem.source)
        for obj, typ in problem.objects.items():
            if typ != "object" and typ not in domain.types:
                raise InputError(f"object {obj!r} has undeclared type {typ!r}", source=problem.source)
        for a in sorted(problem.init):
            self.check_atom(a, where=f"{problem.source}: :init")
        for a in problem.goal_pos + problem.goal_neg:
            self.check_atom(a, where=f"{problem.source}: :goal")
        if problem.goal_rest is not None:
            self._check_goal_formula(problem.goal_rest, set(), f"{problem.source}: :goal")
        self.axioms: Axioms | None = self._ground_axioms() if domain.derived else None
        init = problem.init
        if self.axioms is not None:
            init = self.axioms.closure(init)  # derived atoms written in :init are recomputed, as planners do
        self.init: State = init
        self.goal_pos = frozenset(problem.goal_pos)
        self.goal_neg = frozenset(problem.goal_neg)
        self.goal_formula = None  # the goal beyond its literals (static atoms decided), None: literals only
        if problem.goal_rest is not None:
            g = logic.ground(problem.goal_rest, {}, self.objects_of, self.fixed)
            if g is False:
                g = logic.ground(problem.goal_rest, {}, self.objects_of)
            self.goal_formula = None if g is True else g
        self.has_costs = domain.has_costs

    @classmethod
    def load(cls, domain_path: str | Path, problem_path: str | Path, virtual: Iterable[Schema] = ()) -> "Task":
        return cls(DomainModel.load(domain_path), ProblemModel.load(problem_path), virtual)

    def without_derived(self, state: Iterable[Atom]) -> State:
        """``state`` without its derived atoms: its basic atoms, which decide the derived ones (two states
        with the same basic atoms have the same derived atoms). The state itself in a domain without
        derived predicates."""
        s = state if isinstance(state, frozenset) else frozenset(state)
        return s if self.axioms is None else s - self.axioms.heads

    def fixed(self, a: Atom) -> bool | None:
        """The truth of ``a`` if no action can change it (a static predicate: as in :init), else None."""
        sp = a.find(" ")
        return (a in self.problem.init) if (a[1:sp] if sp > 0 else a[1:-1]) in self.static_predicates else None

    # ---- checking names
    def objects_of(self, typ: str) -> list[str]:
        pool = self._pools.get(typ)
        if pool is None:
            pool = self._pools[typ] = sorted(o for o, t in self.objects.items() if self.domain.is_subtype(t, typ))
        return pool

    def check_atom(self, text: str, where: str = "atom") -> Atom:
        """Canonical form of a ground atom after checking predicate, arity, objects and types."""
        name, args = parse_atom(text)
        types = self.domain.predicates.get(name)
        if types is None:
            raise InputError(f"{where}: unknown predicate {name!r} in {text.strip()}")
        if len(args) != len(types):
            raise InputError(f"{where}: {name} takes {len(types)} arguments, got {len(args)} in {text.strip()}")
        for a, t in zip(args, types):
            self._check_object(a, t, where, text)
        return atom(name, *args)

    def _check_goal_formula(self, f, variables: set[str], where: str) -> None:
        for node, bound, _ in logic.lifted_leaves(f):
            scope = variables | bound
            if node[0] == "=":
                for t in node[1:]:
                    if not t.startswith("?") and t not in self.objects:
                        raise InputError(f"{where}: unknown object {t!r}")
            elif any(t.startswith("?") for t in node[2]):
                types = self.domain.predicates.get(node[1])
                if types is None:
                    raise InputError(f"{where}: unknown predicate {node[1]!r}")
                if len(types) != len(node[2]):
                    raise InputError(f"{where}: {node[1]} takes {len(types)} arguments, got {len(node[2])}")
                for t, typ in zip(node[2], types):
                    if t.startswith("?"):
                        if t not in scope:
                            raise InputError(f"{where}: unbound variable {t}")
                    else:
                        self._check_object(t, typ, where, logic.render_lifted(node))
            else:
                self.check_atom(logic.render_lifted(node), where)

    def _check_object(self, obj: str, typ: str, where: str, text: str) -> None:
        if obj not in self.objects:
            raise InputError(f"{where}: unknown object {obj!r} in {text.strip()}")
        if not self.domain.is_subtype(self.objects[obj], typ):
            raise InputError(f"{where}: {obj!r} is a {self.objects[obj]}, expected a {typ} in {text.strip()}")

    def schema(self, name: str) -> Schema | None:
        return self.domain.schemas.get(name) or self.virtual.get(name)

    def ground(self, name: str, args: Sequence[str], where: str = "action") -> GroundAction:
        """The ground action ``(name args)``; unknown names, wrong arity or types raise InputError."""
        name = name.lower()
        args = tuple(a.lower() for a in args)
        return self._ground_checked(name, args, where)

    @functools.lru_cache(maxsize=65536)
    def _ground_checked(self, name: str, args: tuple[str, ...], where: str) -> GroundAction:
        s = self.schema(name)
        text = atom(name, *args)
        if s is None:
            known = ", ".join(sorted(self.domain.schemas))
            raise InputError(f"{where}: unknown action {name!r} in {text} (known: {known})")
        if len(args) != s.arity:
            raise InputError(f"{where}: {name} takes {s.arity} arguments {s.signature()}, got {len(args)} in {text}")
        for a, (_, t) in zip(args, s.params):
            self._check_object(a, t, where, text)
        return s.ground(args, self)

    def parse_action(self, text: str, where: str = "action") -> GroundAction:
        name, args = parse_atom(text)
        return self.ground(name, args, where)

    # ---- costs
    def cost_of(self, cost, binding: dict[str, str]):
        """The value of a schema's ``cost`` under ``binding``: a number, a function term looked up in the
        problem's :init (a term without a value costs 0, as in unified-planning's default), a sum."""
        if isinstance(cost, (int, float)):
            return cost
        if cost[0] == "sum":
            return sum(self.cost_of(c, binding) for c in cost[1])
        _, fname, terms = cost
        return self.problem.numeric.get(atom(fname, *(binding.get(t, t) for t in terms)), 0)

    def plan_cost(self, plan: Sequence[GroundAction]) -> tuple[float | int, str]:
        """``(total cost, cost kind)``: with :action-costs the sum of the actions' costs
        (``"action-costs"``), otherwise the number of actions (``"unit"``)."""
        if not self.has_costs:
            return len(plan), "unit"
        return sum(ga.cost or 0 for ga in plan), "action-costs"

    # ---- semantics
    def unsatisfied_goals(self, state: State) -> list[str]:
        """Goal atoms the state violates, in the problem's goal order; negative ones as ``(not ...)``;
        then the false parts of the goal formula (`GroundAction.unsatisfied`'s texts)."""
        missing = [a for a in self.problem.goal_pos if a not in state]
        extra = [f"(not {a})" for a in self.problem.goal_neg if a in state]
        if self.goal_formula is None:
            return missing + extra
        return missing + extra + [f.text for f in logic.failures(self.goal_formula, state)]

    def goal_failures(self, state: State) -> list["logic.Failure"]:
        out = [logic.Failure("missing", a, a) for a in self.problem.goal_pos if a not in state]
        out += [logic.Failure("present", f"(not {a})", a) for a in self.problem.goal_neg if a in state]
        if self.goal_formula is not None:
            out += logic.failures(self.goal_formula, state)
        return out

    def goal_list(self) -> list[str]:
        """The goal as prompts write it: positive atoms, then ``(not atom)`` for the negative ones, then
        the goal formula's conjuncts as PDDL text."""
        out = list(self.problem.goal_pos) + [f"(not {a})" for a in self.problem.goal_neg]
        if self.goal_formula is not None:
            g = self.goal_formula
            out += [logic.render(x) for x in (g[1] if g[0] == "and" else (g,))]
        return out

    def is_goal(self, state: State) -> bool:
        return self.goal_pos <= state and not (self.goal_neg & state) and (
            self.goal_formula is None or logic.holds(self.goal_formula, state))

    def grounding_size(self) -> int:
        """How many type-correct ground actions there are (an upper bound of `ground_actions`)."""
        total = 0
        for s in self.domain.schemas.values():
            k = 1
            for _, t in s.params:
                k *= len(self.objects_of(t))
            total += k
        return total

    @functools.cached_property
    def static_predicates(self) -> frozenset[str]:
        """Predicates no action changes (and not derived): their atoms are those of :init forever."""
        changed = set(self.domain.derived)
        for s in self.domain.schemas.values():
            changed |= {p for p, _ in (*s.add, *s.delete)}
            for e in s.effects:
                changed |= {p for p, _ in (*e.add, *e.delete)}
        return frozenset(set(self.domain.predicates) - changed)

    @functools.cached_property
    def ground_actions(self) -> tuple[GroundAction, ...]:
        """Every ground action of the domain (not the virtual ones) that static facts do not rule out, in
        a stable order (parameters in declared order, objects sorted). As planners ground: an action
        whose static precondition literal (a predicate no action changes) or top-level (in)equality is
        false in :init, or whose precondition formula is false on static facts alone, can never apply and
        is left out. (`ground` still builds any action on request, with its full precondition.)"""
        out = []
        for s in self.domain.schemas.values():
            for args in self._bindings(s):
                ga = s.ground(args, self, prune=True)
                if ga is not None:
                    out.append(ga)
        return tuple(out)

    def _bindings(self, s: Schema) -> Iterator[tuple[str, ...]]:
        statics, init = self.static_predicates, self.problem.init
        order = [v for v, _ in s.params]
        index = {v: i for i, v in enumerate(order)}
        pools = [self.objects_of(t) for _, t in s.params]
        checks: list[list] = [[] for _ in order]  # per parameter: constraints complete once it is bound
        narrow: list[list] = [[] for _ in order]  # per parameter: static positive literals to narrow it by

        def last(terms) -> int:
            return max((index[t] for t in terms if t in index), default=-1)

        for positive, lits in ((True, s.pre_pos), (False, s.pre_neg)):
            for p, terms in lits:
                if p not in statics:
                    continue
                k = last(terms)
                if k < 0:
                    if (atom(p, *terms) in init) != positive:
                        return
                    continue
                checks[k].append(("lit", positive, p, terms))
                if positive and terms.count(order[k]) == 1:
                    narrow[k].append((p, terms))
        for positive, t1, t2 in s.eq:
            k = last((t1, t2))
            if k < 0:
                if (t1 == t2) != positive:
                    return
                continue
            checks[k].append(("eq", positive, t1, t2))
        n = len(order)
        binding: dict[str, str] = {}

        def candidates(k: int):
            pool = pools[k]
            v = order[k]
            for p, terms in narrow[k]:
                pos = terms.index(v)
                key = tuple(binding.get(t, t) for j, t in enumerate(terms) if j != pos)
                allowed = self._static_index(p, pos).get(key, ())
                pool = [o for o in pool if o in allowed]
            return pool

        def ok(k: int) -> bool:
            for c in checks[k]:
                if c[0] == "lit":
                    if (atom(c[2], *(binding.get(t, t) for t in c[3])) in init) != c[1]:
                        return False
                elif (binding.get(c[2], c[2]) == binding.get(c[3], c[3])) != c[1]:
                    return False
            return True

        def rec(k: int):
            if k == n:
                yield tuple(binding[v] for v in order)
                return
            v = order[k]
            for o in (candidates(k) if narrow[k] else pools[k]):
                binding[v] = o
                if ok(k):
                    yield from rec(k + 1)
            binding.pop(v, None)

        yield from rec(0)

    def _static_index(self, pred: str, pos: int) -> dict[tuple[str, ...], set[str]]:
        cache = self.__dict__.setdefault("_static_indexes", {})
        idx = cache.get((pred, pos))
        if idx is None:
            idx = {}
            head = f"({pred} "
            for a in self.problem.init:
                if a.startswith(head):
                    args = parse_atom(a)[1]
                    if len(args) > pos:
                        idx.setdefault(args[:pos] + args[pos + 1:], set()).add(args[pos])
            cache[(pred, pos)] = idx
        return idx

    def _ground_axioms(self) -> Axioms:
        strata = []
        heads: set[Atom] = set()
        for names in self.domain.strata():
            rules = []
            for h in names:
                params, body = self.domain.derived[h]
                for combo in product(*(self.objects_of(t) for _, t in params)):
                    b = {v: o for (v, _), o in zip(params, combo)}
                    g = logic.ground(body, b, self.objects_of, self.fixed)
                    if g is False:
                        continue
                    head = atom(h, *combo)
                    heads.add(head)
                    rules.append((head, ("and", ()) if g is True else g))
            strata.append(rules)
        return Axioms(strata, frozenset(heads))

    def successors(self, state: State) -> Iterator[tuple[GroundAction, State]]:
        for ga in self.ground_actions:
            if ga.applicable(state):
                yield ga, ga.apply(state)

    def simulate(self, plan: Sequence[GroundAction], state: State | None = None) -> "Trace":
        """Apply ``plan`` from ``state`` (default: the initial state), stopping at the first step whose
        preconditions do not hold. The one plan-simulation routine: the scorer, the external validator,
        ``ip-validate`` and the runtimes all go through it."""
        cur = self.init if state is None else state
        states = [cur]
        for i, ga in enumerate(plan):
            # `applicable`, inlined: the batch path
            if not (ga.pre_pos <= cur and not ga.pre_neg & cur) or (ga.pre is not None and not logic.holds(ga.pre, cur)):
                return Trace(tuple(states), i, tuple(ga.unsatisfied(cur)))
            cur = ga.apply(cur)
            states.append(cur)
        return Trace(tuple(states), None, ())

    def run(self, plan: Sequence[GroundAction], state: State | None = None) -> list[tuple[list[str], State]]:
        """Per step: unsatisfied preconditions and the state after (unchanged where the step fails);
        the list is as long as the steps tried. A view of `simulate`."""
        trace = self.simulate(plan, state)
        out: list[tuple[list[str], State]] = [([], s) for s in trace.states[1:]]
        if trace.first_failure is not None:
            out.append((list(trace.unsatisfied), trace.final))
        return out


@dataclass(frozen=True)
class Trace:
    """What `Task.simulate` found: ``states[0]`` is the start and ``states[i + 1]`` the state after step
    ``i``, for every step that applied; ``first_failure`` is the 0-based index of the first inapplicable
    step (None if all applied) and ``unsatisfied`` its violated preconditions."""

    states: tuple[State, ...]
    first_failure: int | None
    unsatisfied: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        return self.first_failure is None

    @property
    def final(self) -> State:
        """The last state reached (before a failing step)."""
        return self.states[-1]

    def before(self, index: int) -> State | None:
        """The state in which step ``index`` starts, or None when an earlier step failed."""
        return self.states[index] if index < len(self.states) else None
