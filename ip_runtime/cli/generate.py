"""``ip-generate domain=<d> n=<N> count=<k> seed=<s> out=<dir>``: write a problem set.

Writes ``domain.pddl`` and per problem ``pNN.pddl``, ``pNN.txt`` (the task in natural language) and
``pNN.plan`` (a reference plan whose first line names the planner that produced it), then prints the mean
reference plan length. ``planner.<key>=<value>`` sets the reference planner as in ip-run (conf/config.yaml).
"""

from __future__ import annotations

import sys
from statistics import mean

from ip_runtime.cli.common import cli_main
from ip_runtime.core.errors import InputError

DEFAULTS = {"domain": "blocksworld", "n": 3, "count": 20, "seed": 0, "out": None}
USAGE = "usage: ip-generate [domain=NAME|PATH] [n=N] [count=K] [seed=S] [out=DIR] [planner.KEY=VALUE ...]"


def parse_overrides(argv: list[str], defaults: dict) -> dict:
    """Hydra-style ``key=value`` overrides onto `defaults`; unknown keys and bad integers are errors."""
    cfg = dict(defaults)
    planner: dict = {}
    for arg in argv:
        if arg in ("-h", "--help"):
            raise SystemExit(print(USAGE) or 0)
        key, sep, value = arg.partition("=")
        key = key.lstrip("+")
        if not sep or not key:
            raise InputError(f"expected key=value, got {arg!r} ({USAGE})")
        if key.startswith("planner."):
            planner[key.removeprefix("planner.")] = value
            continue
        if key not in cfg:
            raise InputError(f"unknown key {key!r} (known: {', '.join(cfg)})")
        if isinstance(defaults[key], int):
            try:
                cfg[key] = int(value)
            except ValueError:
                raise InputError(f"{key}: expected an integer, got {value!r}") from None
        else:
            cfg[key] = value
    cfg["planner"] = _planner(planner)
    return cfg


def _planner(overrides: dict[str, str]):
    """conf/config.yaml's `planner` with ``planner.KEY=VALUE`` overrides, checked like ip-run's."""
    import yaml
    from pydantic import ValidationError

    from ip_runtime.planning.planner import PlannerConfig, default_planner

    data = default_planner().model_dump()
    for key, value in overrides.items():
        if key not in data:
            raise InputError(f"unknown key 'planner.{key}' (known: {', '.join('planner.' + k for k in data)})")
        data[key] = yaml.safe_load(value) if value.strip() else None
    try:
        return PlannerConfig.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        raise InputError(f"planner.{'.'.join(str(x) for x in err['loc'])}: {err['msg']}") from None


def generate_main(argv: list[str]) -> int:
    from ip_runtime.domains import load_domain
    from ip_runtime.planning.generators import generate, write_problem_set
    from ip_runtime.sim.checks import require_inverse_map

    cfg = parse_overrides(argv, DEFAULTS)
    if cfg["out"] is not None and not cfg["out"].strip():
        raise InputError("out: must name a folder, got an empty value (leave out= off for the default)")
    domain = load_domain(cfg["domain"])
    out = cfg["out"] or f"outputs/problems/{domain.name}-n{cfg['n']}-s{cfg['seed']}"
    problems = generate(domain, cfg["n"], cfg["count"], cfg["seed"], progress=_Progress(domain.name, cfg["n"]),
                        planner=cfg["planner"])
    require_inverse_map(domain, problems[0].task(domain))
    write_problem_set(domain, problems, out)
    lengths = [len(p.plan) for p in problems]
    by = ", ".join(sorted({p.planner for p in problems if p.planner}))
    print(
        f"{domain.name} n={cfg['n']}: {len(problems)} problems in {out}; "
        f"mean reference plan length {mean(lengths):.2f} (min {min(lengths)}, max {max(lengths)}); planner: {by}"
    )
    return 0


class _Progress:
    """One line on stderr every few seconds once generation has taken more than `after_s` seconds."""

    def __init__(self, name: str, n: int, after_s: float = 2.0, every_s: float = 5.0) -> None:
        self.label = f"ip-generate: {name} n={n}"
        self.after_s, self.every_s = after_s, every_s
        self.shown_at: float | None = None

    def __call__(self, done: int, count: int, elapsed: float) -> None:
        due = self.after_s if self.shown_at is None else self.shown_at + self.every_s
        if elapsed >= due or (self.shown_at is not None and done == count):
            print(f"{self.label}: {done}/{count} problems with reference plans, {elapsed:.0f} s", file=sys.stderr,
                  flush=True)
            self.shown_at = elapsed


def main(argv: list[str] | None = None) -> int:
    return cli_main(generate_main, argv, prog="ip-generate")


if __name__ == "__main__":
    sys.exit(main())
