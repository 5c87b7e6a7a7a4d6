"""``ip-validate DOMAIN PROBLEM PLAN [--json]``: check a plan with the rule-based external validator.

DOMAIN is a domain.pddl file, a domain name (``blocksworld``), a ``domains/<name>`` folder or its
domain.yaml. With a domain.yaml, or a domain.pddl identical to a known domain's, that domain's
hand-written feedback rules are used; any other domain.pddl gets generic messages.

Exit status: 0 valid (every step applies and the goal holds after the last one), 1 invalid, 2 bad input
(unreadable file, PDDL syntax error, unknown action or object, wrong arity, unparseable plan line, a
problem for another domain), always as one line on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ip_runtime.cli._common import cli_main
from ip_runtime.errors import InputError

__all__ = ["main", "resolve_domain"]

EXIT_VALID, EXIT_INVALID = 0, 1


class _Parser(argparse.ArgumentParser):
    """argparse whose usage errors are InputErrors: one line on stderr and exit 2 through `cli_main`."""

    def error(self, message: str):  # type: ignore[override]
        raise InputError(f"{message} (usage: {self.prog} DOMAIN PROBLEM PLAN [--json])")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="ip-validate",
        description="Validate a plan; exit 0 valid, 1 invalid, 2 bad input.",
    )
    p.add_argument("domain", metavar="DOMAIN", help="domain.pddl, a domain name, a domains/<name> folder or domain.yaml")
    p.add_argument("problem", metavar="PROBLEM", help="problem PDDL file")
    p.add_argument("plan", metavar="PLAN", help="plan file: one (action arg ...) per line, ';' comments")
    p.add_argument("--json", action="store_true", help="print the full result as one JSON object")
    return p


def resolve_domain(arg: str):
    """``(Domain or None, DomainModel)`` for the DOMAIN argument; None means generic feedback only."""
    from ip_runtime.domains import DOMAINS_DIR, available_domains, load_domain
    from ip_runtime.sim.model import DomainModel

    p = Path(arg)
    if p.is_dir():
        if (p / "domain.yaml").is_file():
            d = load_domain(p)
            return d, d.model
        if (p / "domain.pddl").is_file():
            p = p / "domain.pddl"
        else:
            raise InputError("domain path is a directory without domain.yaml or domain.pddl", source=arg)
    elif not p.exists():
        if "/" not in arg and "." not in arg:
            d = load_domain(arg)  # a domain name; unknown names are an InputError listing the known ones
            return d, d.model
        raise InputError("domain file not found", source=arg)
    if p.suffix in (".yaml", ".yml"):
        d = load_domain(p)
        return d, d.model
    model = DomainModel.load(p)
    if model.name in available_domains(DOMAINS_DIR):
        known = load_domain(model.name)
        if _same_domain(known.model, model):
            return known, known.model
    return None, model


def _same_domain(a, b) -> bool:
    return (a.schemas, a.predicates, a.constants, a.types) == (b.schemas, b.predicates, b.constants, b.types)


def validate_main(argv: list[str]) -> int:
    from ip_runtime.external_validator import validate_plan
    from ip_runtime.plans import read_plan
    from ip_runtime.sim.model import ProblemModel, Task

    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    domain, model = resolve_domain(args.domain)
    problem = ProblemModel.load(args.problem)
    task = domain.task(problem) if domain is not None else Task(model, problem)
    plan = read_plan(task, args.plan)
    result = validate_plan(domain, task, plan)
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        print(_summary(result, len(plan)))
    return EXIT_VALID if result.valid else EXIT_INVALID


def _summary(result, n_steps: int) -> str:
    if result.valid:
        return f"valid: all {n_steps} steps apply and the goal holds"
    if result.first_failure is not None:
        step = result.steps[result.first_failure]
        head = (
            f"invalid: step {step.index + 1} of {n_steps} {step.action} is not applicable; "
            f"unsatisfied: {', '.join(step.unsatisfied)}"
        )
    else:
        head = (
            f"invalid: all {n_steps} steps apply but the goal does not hold; "
            f"unsatisfied: {', '.join(result.unsatisfied_goals)}"
        )
    return f"{head}\nfeedback: {result.feedback}"


def main(argv: list[str] | None = None) -> int:
    return cli_main(validate_main, argv, prog="ip-validate")


if __name__ == "__main__":
    sys.exit(main())
