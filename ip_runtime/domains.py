"""Domains as data: ``domains/<name>/domain.pddl`` plus ``domain.yaml``, validated by a pydantic schema.

`load_domain("blocksworld")` (or a path to a folder or a domain.yaml) returns a `Domain`: the parsed
PDDL, the spec, the inverse-action map checked against the PDDL, the virtual actions the validator may
reason with, and the task-text renderer. A mistyped or missing key is an `InputError` naming the file
and the key.
"""

from __future__ import annotations

import functools
import logging
import re
from pathlib import Path
from typing import Annotated, Literal, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ip_runtime.core.errors import InputError
from ip_runtime.core.paths import DOMAINS_DIR, REPO_ROOT
from ip_runtime.sim.model import (
    Atom,
    DomainModel,
    GroundAction,
    ProblemModel,
    Schema,
    Task,
    canonical,
    parse_atom,
)

__all__ = [
    "REPO_ROOT",
    "DOMAINS_DIR",
    "DomainSpec",
    "Domain",
    "load_domain",
    "available_domains",
    "NoInverseError",
]

log = logging.getLogger(__name__)



class NoInverseError(InputError):
    """`Domain.inverse` of an action that has no inverse (`Domain.no_inverse` says why)."""

    def __init__(self, action: str, reason: str, source: str | None = None) -> None:
        super().__init__(f"inverse.{action}: the action has no inverse: {reason}", source=source)
        self.action = action
        self.reason = reason


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ObjectSpec(_Strict):
    """How the objects of one type are named and counted: ``prefix`` + index, ``count`` = N or a number."""

    prefix: str
    count: Union[int, Literal["n"]]
    description: str = ""


class InverseSpec(_Strict):
    """The inverse of an action: the action to apply and which of the original arguments it takes."""

    action: str
    args: list[int]


class NoInverseSpec(_Strict):
    """``<action>: {none: <reason>}`` (or ``<action>: none``): the action has no inverse. The inverse-prompt
    method judges its steps by the method's ``no_inverse`` setting (docs/pipeline.md)."""

    none: str = "declared in domain.yaml"


class VirtualAction(_Strict):
    """An action that exists only in the validator's reasoning (never in a plan): its parameters and
    literal lists, or (for conditions and conditional or universal effects) ``pddl``, one ``(:action
    <name> ...)`` text read as the domain file's actions are (``ip-validate --inverse-map`` writes it)."""

    parameters: list[str] = []  # "?i - ingredient"
    precondition: list[str] = []
    add: list[str] = []
    delete: list[str] = []
    pddl: str | None = None
    description: str = ""


class GoalTemplate(_Strict):
    template: str
    group_by: int | None = None  # merge atoms sharing this argument: "{0} contains {1}" -> "pot1 contains a, b"
    join: str = ", "


class TaskText(_Strict):
    """Natural-language task text. Templates use ``{n}`` and atom arguments ``{0}``, ``{1}``.

    Every key has a generic default, so a foreign domain may give only the templates it wants: ``intro``
    None lists the problem's objects by type, a predicate without a template is said as the atom itself
    (``(at tru1 pos1).``), and negative goal literals are said only with a ``goal_negative`` template.
    """

    intro: str | None = None
    init_intro: str = "Initially:"
    init: dict[str, str | None] = {}  # predicate -> sentence template; None: not said
    goal_intro: str = "Your goal is: "
    goal: dict[str, Union[str, GoalTemplate]] = {}
    goal_negative: str | None = None  # e.g. "{atom} must not hold"; None: negative goal literals not said
    goal_outro: str = ""


class _GeneratorSpec(_Strict):
    max_n: int | None = Field(None, ge=1)  # largest n whose optimal reference plans stay cheap (None: no bound)


class TowersGenerator(_GeneratorSpec):
    """ISR-LLM's blocksworld: random layered start, the goal one full tower in random order."""

    kind: Literal["towers"]
    type: str = "block"
    on: str = "on"
    on_table: str = "on-table"
    clear: str = "clear"


class PlacementGenerator(_GeneratorSpec):
    """Items (and agents) placed uniformly over locations; items get uniform goal locations."""

    kind: Literal["placement"]
    item_type: str
    item_predicate: str  # (pred item location)
    location_type: str
    agents: dict[str, str] = {}  # agent object -> predicate (pred agent location)


class RecipesGenerator(_GeneratorSpec):
    """Each container gets a random set of distinct items; success is an exact match of contents."""

    kind: Literal["recipes"]
    container_type: str
    item_type: str
    predicate: str  # (pred container item)
    min_items: int = 2
    max_items: int = 4
    exact: bool = True  # forbid every other (container, item) pair with negative goal literals


class RandomWalkGenerator(_GeneratorSpec):
    """Any domain: the start is a given initial state (``init``, over ``objects`` and constants, or the
    ``init_problem`` file's), optionally moved by a random walk of ``start_walk`` steps; the goal is the
    atoms a further random walk of ``min_length``..``max_length`` steps changed (at most ``max_goal``
    of them, in atom order)."""

    kind: Literal["random_walk"]
    init: list[str] = []
    init_problem: str | None = None  # a problem file relative to the domain folder: its objects and :init
    start_walk: int = Field(0, ge=0)
    min_length: int = Field(2, ge=1)
    max_length: int = Field(6, ge=1)
    max_goal: int | None = Field(None, ge=1)


Generator = Annotated[
    Union[TowersGenerator, PlacementGenerator, RecipesGenerator, RandomWalkGenerator], Field(discriminator="kind")
]


class FeedbackRule(_Strict):
    """A pre-defined external-validator message for one error type.

    ``when`` is a precondition literal of ``action`` over its parameter names (``"(clear ?ob)"``,
    ``"(not (picked ?i))"``) that the step violates. ``lookup`` binds extra names by matching a pattern
    with one free variable against the state (``{"top": "(on ?top ?ob)"}``). The message may use the
    action's parameters without ``?``, the lookups, ``{step}`` (1-based) and ``{action}``.
    """

    action: str
    when: str
    lookup: dict[str, str] = {}
    message: str


class GoalFeedbackRule(_Strict):
    """A message for an unsatisfied goal literal matching ``when`` (``"(on ?x ?y)"``, ``"(not (contain ?p ?i))"``)."""

    when: str
    message: str


class DomainSpec(_Strict):
    """domain.yaml. Only ``name`` is required: objects come from the problem files, the inverse map is
    derived from the PDDL, the task text is rendered generically, demos are built by the simulator."""

    name: str
    version: int = 1  # bump on any change that can change scores
    description: str = ""
    pddl: str = "domain.pddl"
    objects: dict[str, ObjectSpec] = {}  # numbered objects of generated problems; {}: the problem file's
    size_type: str | None = None  # the type whose objects count as the size n; None: a count-n type, else all objects
    static_init: list[str] = []
    task_text: TaskText = TaskText()
    # actions left out are derived from the PDDL (or get a virtual inverse, or none); "none": no inverse
    inverse: dict[str, Union[InverseSpec, NoInverseSpec, Literal["none"]]] = {}
    virtual_actions: dict[str, VirtualAction] = {}
    generator: Generator | None = None  # None: the domain runs given problem sets only
    feedback: list[FeedbackRule] = []
    goal_feedback: list[GoalFeedbackRule] = []
    demos: str | None = "demos.yaml"  # "none"/null: no demos; a missing file: built by the simulator
    demo_problem: str | None = None  # the problem demos are built from; None: drawn from the problem set's first
    reference_search: int = Field(100_000, ge=0)  # A* expansions for a problem without a .plan; then none

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        v = v.lower()  # PDDL names are case-insensitive: Storage-Propositional is storage-propositional
        if not re.fullmatch(r"[a-z][a-z0-9_-]*", v):
            raise ValueError("must be letters, digits, '-' or '_', starting with a letter (compared case-insensitively)")
        return v


def _virtual_from_pddl(model: DomainModel, name: str, v: VirtualAction, src: str) -> Schema:
    """``virtual_actions.<name>.pddl``: the action read within the domain file (its types, constants and
    predicates), as a virtual schema named ``name``."""
    import dataclasses

    key = f"virtual_actions.{name}"
    if v.parameters or v.precondition or v.add or v.delete:
        raise InputError(f"{key}: give either pddl or parameters/precondition/add/delete, not both", source=src)
    m = re.match(r"\s*\(\s*:action\s+([^\s()]+)", v.pddl, flags=re.I)
    if not m:
        raise InputError(f"{key}.pddl: expected '(:action {name} :parameters (...) ...)', got {v.pddl[:60]!r}",
                         source=src)
    if m.group(1).lower() != name.lower():
        raise InputError(f"{key}.pddl: the action is named {m.group(1)!r}, expected {name!r}", source=src)
    raw = model.text_raw or model.text
    end = raw.rstrip().rfind(")")
    try:
        parsed = DomainModel.parse(raw[:end] + "\n" + v.pddl + "\n)", source=model.source)
    except InputError as exc:
        raise InputError(f"{key}.pddl: {str(exc).split(': ', 1)[-1]}", source=src) from None
    schema = parsed.schemas.get(name.lower())
    if schema is None:  # pragma: no cover - the name was checked above
        raise InputError(f"{key}.pddl: no action {name!r} in it", source=src)
    return dataclasses.replace(schema, virtual=True)


def _validation_message(exc: ValidationError) -> str:
    parts = []
    for err in exc.errors()[:3]:
        loc = ".".join(str(x) for x in err["loc"] if not str(x).startswith(("function-after", "tagged-union")))
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        elif err["type"] == "missing":
            msg = "missing key"
        parts.append(f"{loc or '<top>'}: {msg}")
    return "; ".join(parts)


class Domain:
    """A loaded domain: spec, PDDL model, inverse map and virtual actions, task-text rendering."""

    def __init__(self, spec: DomainSpec, folder: Path, model: DomainModel, spec_path: Path) -> None:
        self.spec = spec
        self.folder = folder
        self.model = model
        self.spec_path = spec_path
        self.name = spec.name
        self.pddl_path = folder / spec.pddl
        self.virtual: dict[str, Schema] = {}
        for vname, v in spec.virtual_actions.items():
            if v.pddl is not None:
                self.virtual[vname] = _virtual_from_pddl(model, vname, v, str(spec_path))
                continue
            params = []
            for p in v.parameters:
                m = re.fullmatch(r"\s*\??([\w-]+)\s*-\s*([\w-]+)\s*", p)
                if not m:
                    raise InputError(f"virtual_actions.{vname}.parameters: expected '?var - type', got {p!r}", source=str(spec_path))
                params.append((m.group(1), m.group(2)))
            self.virtual[vname] = model.schema_from_spec(
                vname, params, v.precondition, v.add, v.delete, where=f"{spec_path}: virtual_actions.{vname}"
            )
        self._check_inverse_map()
        # action -> InverseEntry; the hand-written entries now, the others once derived (`derive_inverses`)
        from ip_runtime.sim.inverse import InverseEntry

        self.inverse_entries: dict[str, InverseEntry] = {}
        for name, inv in spec.inverse.items():
            if isinstance(inv, InverseSpec):
                self.inverse_entries[name] = InverseEntry(inv.action, tuple(inv.args), "given")
            else:
                why = inv.none if isinstance(inv, NoInverseSpec) else NoInverseSpec().none
                self.inverse_entries[name] = InverseEntry("", (), "none", reason=why, given=True)
        for t in (spec.size_type,) if spec.size_type else ():
            if t not in model.types and t != "object":
                raise InputError(f"size_type: {t!r} is not a type of {self.pddl_path.name}", source=str(spec_path))

    # ---- inverse actions
    def _check_inverse_map(self) -> None:
        src = str(self.spec_path)
        for name, inv in self.spec.inverse.items():
            schema = self.model.schemas.get(name)
            if schema is None:
                raise InputError(f"inverse.{name}: not an action of {self.pddl_path.name}", source=src)
            if not isinstance(inv, InverseSpec):  # declared without an inverse
                continue
            target = self.model.schemas.get(inv.action) or self.virtual.get(inv.action)
            if target is None:
                raise InputError(
                    f"inverse.{name}.action: {inv.action!r} is neither a PDDL action nor a virtual action", source=src
                )
            if len(inv.args) != target.arity or any(not 0 <= i < schema.arity for i in inv.args):
                raise InputError(
                    f"inverse.{name}.args: {inv.args} does not map {schema.signature()} onto {target.signature()}",
                    source=src,
                )

    @property
    def needs_derivation(self) -> bool:
        return any(name not in self.inverse_entries for name in self.model.schemas)

    def derive_inverses(self, tasks: list[Task] | Task, force: bool = False) -> dict:
        """Derive the inverse of every action domain.yaml leaves out, checked on states sampled from
        ``tasks`` (10 random walks of 25 steps each, seed 0, as `checks.require_inverse_map`); actions no
        PDDL action undoes get a virtual inverse. Returns the whole map (``InverseEntry`` per action)."""
        from ip_runtime.sim.checks import sample_states
        from ip_runtime.sim.inverse import derive_inverse_map

        if not self.needs_derivation and not force:
            return self.inverse_entries
        tasks = [tasks] if isinstance(tasks, Task) else list(tasks)
        # a derivation again (force) starts from domain.yaml's virtual actions, not the last derivation's
        self.virtual = {n: v for n, v in self.virtual.items() if n in self.spec.virtual_actions}
        plain = [Task(self.model, t.problem, self.virtual.values()) for t in tasks]
        given = {n: (e.action, e.args) if e.exists else e.reason for n, e in self.inverse_entries.items() if e.given
                 or e.kind == "given"}
        def more(k: int):  # longer walks while some action never applied
            return [(t, sample_states(t, walks=20, length=60, seed=k)) for t in plain]

        entries, built = derive_inverse_map(
            self.model, [(t, sample_states(t, walks=10, length=25, seed=0)) for t in plain], more, given,
            self.virtual,
        )
        self.virtual.update(built)
        self.inverse_entries = entries
        derived = [n for n, e in entries.items() if e.kind == "derived"]
        virtual = [n for n, e in entries.items() if e.kind == "virtual"]
        none = [n for n, e in entries.items() if e.kind == "none" and not e.given]
        if derived or virtual or none:
            log.info("%s: inverse map derived from %s (%d by actions%s%s); `ip-validate --inverse-map %s` prints it",
                     self.name, self.pddl_path.name, len(derived),
                     f", virtual inverses for {', '.join(virtual)}" if virtual else "",
                     f", no inverse for {', '.join(none)}" if none else "", self.folder)
        return entries

    @property
    def inverse_map(self) -> dict[str, "InverseSpec | NoInverseSpec"]:
        """Action -> inverse (action and argument indices), hand-written and derived entries alike; an
        action without inverse maps to a `NoInverseSpec` holding the reason."""
        return {n: InverseSpec(action=e.action, args=list(e.args)) if e.exists else NoInverseSpec(none=e.reason)
                for n, e in self.inverse_entries.items()}

    def no_inverse(self, action_name: str) -> str | None:
        """Why the action has no inverse (one line), or None when it has one (or is not derived yet)."""
        e = self.inverse_entries.get(action_name)
        return e.reason if e is not None and not e.exists else None

    @property
    def inverse_actions(self) -> list[str]:
        """The actions that have an inverse, in the map's order."""
        return [n for n, e in self.inverse_entries.items() if e.exists]

    def _entry(self, action_name: str):
        e = self.inverse_entries.get(action_name)
        if e is None:
            if action_name in self.model.schemas:
                raise InputError(f"inverse.{action_name}: not derived yet (load a problem of {self.name} first)")
            raise InputError(f"no inverse for action {action_name!r} in domain {self.name}")
        if not e.exists:
            raise NoInverseError(action_name, e.reason, str(self.spec_path))
        return e

    def inverse_schema(self, action_name: str) -> Schema:
        e = self._entry(action_name)
        return self.model.schemas.get(e.action) or self.virtual[e.action]

    def inverse(self, ga: GroundAction, task: Task | None = None) -> GroundAction:
        """The inverse of a ground action: applied right after it, it restores the state. ``task`` gives
        the objects a universal effect ranges over (and the derived predicates); a STRIPS inverse needs
        none. An action without inverse raises `NoInverseError` (`no_inverse` says so first)."""
        e = self._entry(ga.name)
        return self.inverse_schema(ga.name).ground([ga.args[i] for i in e.args], task)

    def inverse_descriptions(self) -> list[str]:
        """One line per action for prompts: ``pickup ?ob <-> putdown ?ob`` and the virtual ones' meaning."""
        out = []
        for name, e in self.inverse_entries.items():
            s = self.model.schemas[name]
            args = [v for v, _ in s.params]
            if not e.exists:  # the cause, without the sampled witness (prompts stay short)
                why = re.split(r" \((?:not injective|no action or virtual inverse)", e.reason)[0]
                out.append(f"({name} {' '.join(args)}) has no inverse: {why}")
                continue
            target = self.inverse_schema(name)
            line = f"({name} {' '.join(args)}) is undone by ({e.action} {' '.join(args[i] for i in e.args)})"
            if target.virtual:
                spec = self.spec.virtual_actions.get(e.action)
                desc = spec.description if spec else f"undoes {name} exactly"
                line += f" [a virtual action used only for checking{': ' + desc if desc else ''}]"
            out.append(line)
        return out

    # ---- objects and problems
    def object_names(self, n: int) -> dict[str, list[str]]:
        """Problem objects per type for size ``n`` (constants excluded); {} when objects come from problem files."""
        out = {}
        for typ, o in self.spec.objects.items():
            k = n if o.count == "n" else o.count
            out[typ] = [f"{o.prefix}{i}" for i in range(1, k + 1)]
        return out

    def size_of(self, problem: ProblemModel) -> int:
        """The size n of a problem: the objects of the count-n type (or ``size_type``), else all its objects."""
        typ = self.spec.size_type or next((t for t, o in self.spec.objects.items() if o.count == "n"), None)
        if typ is None:
            return len(problem.objects)
        return sum(1 for t in problem.objects.values() if self.model.is_subtype(t, typ))

    def task(self, problem: ProblemModel, derive: bool = True) -> Task:
        """The task of a problem; the first task of a domain with underived inverses derives them."""
        if derive and self.needs_derivation:
            self.derive_inverses(Task(self.model, problem, self.virtual.values()))
        return Task(self.model, problem, self.virtual.values())

    def load_task(self, problem_path: str | Path) -> Task:
        return self.task(ProblemModel.load(problem_path))

    def problem_pddl(
        self, name: str, n: int, init: list[Atom], goal_pos: list[Atom], goal_neg: list[Atom] = (),
        objects: dict[str, str] | None = None,
    ) -> str:
        """PDDL text of a problem; atoms kept in the given order (the goal order is meaningful).

        ``objects`` (object -> type, as `ProblemModel.objects`) replaces the numbered objects of size ``n``.
        """
        if objects is None:
            objs = self.object_names(n)
        else:
            objs = {}
            for o, t in objects.items():
                objs.setdefault(t, []).append(o)
        lines = [f"(define (problem {name})", f"  (:domain {self.model.name})", "  (:objects"]
        for typ, names in objs.items():
            lines.append(f"    {' '.join(names)} - {typ}")
        lines.append("  )")
        lines.append("  (:init")
        lines += [f"    {a}" for a in init]
        lines.append("  )")
        lines.append("  (:goal (and")
        lines += [f"    {a}" for a in goal_pos]
        lines += [f"    (not {a})" for a in goal_neg]
        lines.append("  ))")
        lines.append(")")
        return "\n".join(lines) + "\n"

    def task_text(self, n: int, init: list[Atom], goal_pos: list[Atom], goal_neg: list[Atom] = (),
                  objects: dict[str, str] | None = None, goal_formula: list[str] = ()) -> str:
        """The task in natural language, worded like ISR-LLM's prompts (or generically, see `TaskText`).
        ``goal_formula``: the goal's parts that are not literals (``forall``, ``or``, ...), as PDDL text
        (`Task.goal_list` beyond the literals); they are said as written."""
        t = self.spec.task_text
        intro = t.intro.format(n=n) if t.intro is not None else _generic_intro(objects or {})
        sentences = [intro, t.init_intro]
        for a in init:
            pred, args = parse_atom(a)
            tpl = t.init[pred] if pred in t.init else "{atom}."
            if tpl is None:
                continue
            sentences.append(tpl.format(*args, n=n, atom=a))
        phrases: list[str] = []
        groups: dict[tuple[str, str], list[tuple[str, ...]]] = {}
        order: list[tuple[str, str]] = []
        for a in goal_pos:
            pred, args = parse_atom(a)
            tpl = t.goal.get(pred)
            if tpl is None:
                phrases.append(a)
            elif isinstance(tpl, str):
                phrases.append(tpl.format(*args, n=n))
            elif tpl.group_by is None:
                phrases.append(tpl.template.format(*args, n=n))
            else:
                key = (pred, args[tpl.group_by])
                if key not in groups:
                    groups[key] = []
                    order.append(key)
                    phrases.append(f"\0{len(order) - 1}")
                groups[key].append(args)
        for i, key in enumerate(order):
            tpl = t.goal[key[0]]
            assert isinstance(tpl, GoalTemplate)
            rows = groups[key]
            merged = []
            for j in range(len(rows[0])):
                vals = list(dict.fromkeys(r[j] for r in rows))
                merged.append(tpl.join.join(vals))
            phrases[phrases.index(f"\0{i}")] = tpl.template.format(*merged, n=n)
        if t.goal_negative is not None:
            for a in goal_neg:
                _, args = parse_atom(a)
                phrases.append(t.goal_negative.format(*args, n=n, atom=a))
        phrases += list(goal_formula)
        goal = t.goal_intro.format(n=n) + _english_list(phrases, grouped=bool(order)) + "."
        text = " ".join(s for s in sentences if s) + " " + goal
        if t.goal_outro:
            text += " " + t.goal_outro.format(n=n)
        return text

    def init_atoms(self) -> list[Atom]:
        return [canonical(a) for a in self.spec.static_init]

    def demos_path(self) -> Path | None:
        """The demos file; None for ``demos: none`` / null, or when the file does not exist (then the
        demos are built by the simulator, see `has_demo_file`)."""
        if not self.spec.demos or self.spec.demos == "none":
            return None
        return self.folder / self.spec.demos

    @property
    def builds_demos(self) -> bool:
        """No demos file although demos are wanted: `ip_runtime.planning.demos` builds them."""
        p = self.demos_path()
        return p is not None and not p.exists() and self.spec.demos == "demos.yaml"


def _generic_intro(objects: dict[str, str]) -> str:
    by_type: dict[str, list[str]] = {}
    for o, t in objects.items():
        by_type.setdefault(t, []).append(o)
    if not by_type:
        return ""
    parts = [f"{', '.join(names)} ({t})" for t, names in by_type.items()]
    return "The objects are " + _english_list(parts) + "."


def _english_list(items: list[str], grouped: bool = False) -> str:
    if grouped:
        return ". ".join(items)
    if len(items) <= 1:
        return "".join(items)
    if len(items) == 2:
        return f"{items[0]} and {items[1]}"
    return ", ".join(items[:-1]) + ", and " + items[-1]


def available_domains(root: Path = DOMAINS_DIR) -> list[str]:
    return sorted(p.name for p in root.iterdir() if (p / "domain.yaml").is_file())


@functools.cache
def _load(path: Path) -> Domain:
    if path.is_dir():
        if not (path / "domain.yaml").is_file() and (path / "domain.pddl").is_file():
            # a folder with only domain.pddl: the spec is the PDDL's name, everything else by default
            model = DomainModel.load(path / "domain.pddl")
            try:
                spec = DomainSpec(name=model.name)
            except ValidationError as exc:
                raise InputError(f"domain name {model.name!r}: {_validation_message(exc)}", source=str(path)) from None
            return Domain(spec, path, model, path / "domain.pddl")
        path = path / "domain.yaml"
    if not path.is_file():
        raise InputError("domain spec not found", source=str(path))
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the domain spec: {getattr(exc, 'strerror', None) or exc}", source=str(path)) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise InputError(f"YAML syntax error: {getattr(exc, 'problem', exc)}", source=str(path),
                         line=(mark.line + 1) if mark else None) from None
    if not isinstance(raw, dict):
        raise InputError("expected a mapping at the top level", source=str(path))
    try:
        spec = DomainSpec.model_validate(raw)
    except ValidationError as exc:
        raise InputError(_validation_message(exc), source=str(path)) from None
    folder = path.parent
    model = DomainModel.load(folder / spec.pddl)
    if model.name != spec.name:
        raise InputError(f"name: {spec.name!r} but {spec.pddl} defines domain {model.name!r}", source=str(path))
    return Domain(spec, folder, model, path)


def load_domain(name_or_path: str | Path) -> Domain:
    """A domain by name (a folder under ``domains/``) or by path to its folder or its domain.yaml."""
    p = Path(name_or_path)
    if not p.exists() and "/" not in str(name_or_path) and not str(name_or_path).endswith(".yaml"):
        p = DOMAINS_DIR / str(name_or_path)
        if not p.exists():
            known = ", ".join(available_domains())
            raise InputError(f"unknown domain {name_or_path!r} (known: {known})")
    return _load(p.resolve())
