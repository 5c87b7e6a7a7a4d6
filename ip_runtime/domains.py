"""Domains as data: ``domains/<name>/domain.pddl`` plus ``domain.yaml``, validated by a pydantic schema.

`load_domain("blocksworld")` (or a path to a folder or a domain.yaml) returns a `Domain`: the parsed
PDDL, the spec, the inverse-action map checked against the PDDL, the virtual actions the validator may
reason with, and the task-text renderer. A mistyped or missing key is an `InputError` naming the file
and the key.
"""

from __future__ import annotations

import functools
import re
from pathlib import Path
from typing import Annotated, Literal, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ip_runtime.errors import InputError
from ip_runtime.sim.model import (
    Atom,
    DomainModel,
    GroundAction,
    ProblemModel,
    Schema,
    State,
    Task,
    atom,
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
]

REPO_ROOT = Path(__file__).resolve().parent.parent
DOMAINS_DIR = REPO_ROOT / "domains"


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


class VirtualAction(_Strict):
    """An action that exists only in the validator's reasoning (never in a plan)."""

    parameters: list[str]  # "?i - ingredient"
    precondition: list[str] = []
    add: list[str] = []
    delete: list[str] = []
    description: str = ""


class GoalTemplate(_Strict):
    template: str
    group_by: int | None = None  # merge atoms sharing this argument: "{0} contains {1}" -> "pot1 contains a, b"
    join: str = ", "


class TaskText(_Strict):
    """Natural-language task text. Templates use ``{n}`` and atom arguments ``{0}``, ``{1}``."""

    intro: str
    init_intro: str = "Initially:"
    init: dict[str, str | None]  # predicate -> sentence template; None: not said
    goal_intro: str
    goal: dict[str, Union[str, GoalTemplate]]
    goal_outro: str = ""


class TowersGenerator(_Strict):
    """ISR-LLM's blocksworld: random layered start, the goal one full tower in random order."""

    kind: Literal["towers"]
    type: str = "block"
    on: str = "on"
    on_table: str = "on-table"
    clear: str = "clear"


class PlacementGenerator(_Strict):
    """Items (and agents) placed uniformly over locations; items get uniform goal locations."""

    kind: Literal["placement"]
    item_type: str
    item_predicate: str  # (pred item location)
    location_type: str
    agents: dict[str, str] = {}  # agent object -> predicate (pred agent location)


class RecipesGenerator(_Strict):
    """Each container gets a random set of distinct items; success is an exact match of contents."""

    kind: Literal["recipes"]
    container_type: str
    item_type: str
    predicate: str  # (pred container item)
    min_items: int = 2
    max_items: int = 4
    exact: bool = True  # forbid every other (container, item) pair with negative goal literals


Generator = Annotated[Union[TowersGenerator, PlacementGenerator, RecipesGenerator], Field(discriminator="kind")]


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
    name: str
    version: int = 1  # bump on any change that can change scores
    description: str
    pddl: str = "domain.pddl"
    objects: dict[str, ObjectSpec]
    static_init: list[str] = []
    task_text: TaskText
    inverse: dict[str, InverseSpec]
    virtual_actions: dict[str, VirtualAction] = {}
    generator: Generator
    feedback: list[FeedbackRule] = []
    goal_feedback: list[GoalFeedbackRule] = []
    demos: str | None = "demos.yaml"

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not re.fullmatch(r"[a-z][a-z0-9_-]*", v):
            raise ValueError("must be lower case letters, digits, '-' or '_'")
        return v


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

    # ---- inverse actions
    def _check_inverse_map(self) -> None:
        src = str(self.spec_path)
        for name in self.model.schemas:
            if name not in self.spec.inverse:
                raise InputError(
                    f"inverse.{name}: missing key (every action of {self.pddl_path.name} needs an inverse; "
                    "undo an irreversible effect with a virtual action)",
                    source=src,
                )
        for name, inv in self.spec.inverse.items():
            schema = self.model.schemas.get(name)
            if schema is None:
                raise InputError(f"inverse.{name}: not an action of {self.pddl_path.name}", source=src)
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

    def inverse_schema(self, action_name: str) -> Schema:
        inv = self.spec.inverse[action_name]
        return self.model.schemas.get(inv.action) or self.virtual[inv.action]

    def inverse(self, ga: GroundAction) -> GroundAction:
        """The inverse of a ground action: applied right after it, it restores the state."""
        inv = self.spec.inverse.get(ga.name)
        if inv is None:
            raise InputError(f"no inverse for action {ga.name!r} in domain {self.name}")
        return self.inverse_schema(ga.name).ground([ga.args[i] for i in inv.args])

    def inverse_descriptions(self) -> list[str]:
        """One line per action for prompts: ``pickup ?ob <-> putdown ?ob`` and the virtual ones' meaning."""
        out = []
        for name, inv in self.spec.inverse.items():
            s = self.model.schemas[name]
            args = [v for v, _ in s.params]
            target = self.inverse_schema(name)
            line = f"({name} {' '.join(args)}) is undone by ({inv.action} {' '.join(args[i] for i in inv.args)})"
            if target.virtual:
                desc = self.spec.virtual_actions[inv.action].description
                line += f" [a virtual action used only for checking{': ' + desc if desc else ''}]"
            out.append(line)
        return out

    # ---- objects and problems
    def object_names(self, n: int) -> dict[str, list[str]]:
        """Problem objects per type for size ``n`` (constants excluded)."""
        out = {}
        for typ, o in self.spec.objects.items():
            k = n if o.count == "n" else o.count
            out[typ] = [f"{o.prefix}{i}" for i in range(1, k + 1)]
        return out

    def task(self, problem: ProblemModel) -> Task:
        return Task(self.model, problem, self.virtual.values())

    def load_task(self, problem_path: str | Path) -> Task:
        return self.task(ProblemModel.load(problem_path))

    def problem_pddl(
        self, name: str, n: int, init: list[Atom], goal_pos: list[Atom], goal_neg: list[Atom] = ()
    ) -> str:
        """PDDL text of a problem; atoms kept in the given order (the goal order is meaningful)."""
        objs = self.object_names(n)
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

    def task_text(self, n: int, init: list[Atom], goal_pos: list[Atom]) -> str:
        """The task in natural language, worded like ISR-LLM's prompts."""
        t = self.spec.task_text
        sentences = [t.intro.format(n=n), t.init_intro]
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
        goal = t.goal_intro.format(n=n) + _english_list(phrases, grouped=bool(order)) + "."
        text = " ".join(s for s in sentences if s) + " " + goal
        if t.goal_outro:
            text += " " + t.goal_outro.format(n=n)
        return text

    def init_atoms(self) -> list[Atom]:
        return [canonical(a) for a in self.spec.static_init]

    def demos_path(self) -> Path | None:
        return self.folder / self.spec.demos if self.spec.demos else None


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
        path = path / "domain.yaml"
    if not path.is_file():
        raise InputError("domain spec not found", source=str(path))
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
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
