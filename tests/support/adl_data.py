"""Helpers shared by several test modules."""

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
