"""The ADL toy domains of tests/data/adl as (domain, problem) paths: `ROOMS` (conditional, universal and nested effects,
quantified preconditions, equality, constants), `TOLL` (action costs) and `REACH` (derived predicates); `PUBLISHED`, the
published IPC domains of tests/data/ipc that declare :adl alone; `_up_problem`, unified-planning's reading of a pair.
Used by the simulator, planner, Fast Downward, scoring, domain, validator and ip-validate tests."""

from __future__ import annotations

from pathlib import Path

DATA = Path(__file__).resolve().parents[1] / "data" / "adl"

ROOMS = (DATA / "rooms-domain.pddl", DATA / "rooms-p01.pddl")

TOLL = (DATA / "tollroad-domain.pddl", DATA / "tollroad-p01.pddl")

REACH = (DATA / "reach-domain.pddl", DATA / "reach-p01.pddl")

def _up_problem(domain: Path, problem: Path):
    from unified_planning.io import PDDLReader

    return PDDLReader().parse_problem(str(domain), str(problem))

PUBLISHED = ["miconic-full-adl", "caldera-split", "labyrinth"]
