"""The shipped IPC data (``tests/data/ipc/<domain>/``) and unified-planning's reading of it, for the simulator's
random-walk, Fast Downward, ip-validate --batch and published-ADL tests and benchmarks/bench_ipc.py (plain functions, no
fixtures): the domain folders, their problems and Fast Downward's plans, a plan's lines and stated cost, a domain's
derived predicates, `mutations` (three mutations of a plan, as benchmarks/ipc_census.py makes them), and `up_problem`,
unified-planning's reading of a pair or the exception it raised."""

from __future__ import annotations

import functools
import os
import re
from pathlib import Path

from support.benchmarks import benchmark

mutations = benchmark("ipc_census").mutations  # three mutations of a plan, as the census makes them
from support.planning import up_env

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

IPC = Path(__file__).resolve().parents[1] / "data" / "ipc"


def folders() -> list[Path]:
    """Every shipped domain folder: a ``domain.pddl`` beside problem files."""
    return sorted(p.parent for p in IPC.glob("*/domain.pddl"))


def problems(folder: Path) -> list[Path]:
    """The problem files of a folder (any ``.pddl`` name but the domain's, any case)."""
    return sorted(p for p in folder.iterdir() if p.suffix.lower() == ".pddl" and p.name != "domain.pddl")


def plans(folder: Path) -> list[tuple[Path, Path]]:
    """(problem, plan) for every ``<stem>.plan`` beside a problem."""
    return [(p, p.with_suffix(".plan")) for p in problems(folder) if p.with_suffix(".plan").is_file()]


def derived_predicates(domain: Path) -> set[str]:
    """Names of the ``:derived`` predicates of a domain file, lower case (read from the text itself)."""
    text = re.sub(r";[^\n]*", "", domain.read_text(encoding="utf-8")).lower()
    return set(re.findall(r"\(\s*:derived\s*\(\s*([^\s()]+)", text))


def plan_lines(plan: Path) -> list[str]:
    """The action lines of a plan file, comments dropped."""
    out = []
    for raw in plan.read_text(encoding="utf-8").splitlines():
        line = raw.split(";", 1)[0].strip()
        if line:
            out.append(line)
    return out


def plan_cost(plan: Path) -> int | None:
    """The cost Fast Downward wrote in its ``; cost = N (...)`` line, if any."""
    m = re.search(r";\s*cost\s*=\s*(\d+)", plan.read_text(encoding="utf-8"))
    return int(m.group(1)) if m else None




@functools.cache
def up_reader():
    from unified_planning.io import PDDLReader

    return PDDLReader(up_env())


def up_problem(domain: Path, problem: Path):
    """unified-planning's reading of the files, or the exception it raised (it does not read every file:
    ``(either ...)`` types and ``:derived`` are outside its PDDL reader)."""
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return up_reader().parse_problem(str(domain), str(problem))
    except Exception as exc:  # noqa: BLE001 - any refusal means: no reference for this file
        return exc
