"""Real runs made with the scripted engine (tests/support/scripted.py), with deterministic mistakes, for the viewer.

`Flawed` wraps the simulator-backed `Oracle` and, per episode (seeded by the task text), makes the kinds of mistakes a
real model makes: a wrong claimed state in the first planning pass (the validator catches it, the planner gets feedback
and re-plans), a validator that accepts a wrong step (a false accept), a translation with a missing and an extra atom.
The runs go through `ip_runtime.run.job.run`, so their records and transcripts are exactly what `ip-run` writes.

`make_run` makes one run and `make_sweep` a Hydra-sweep-shaped folder of them (the viewer tests, the runner's page test,
benchmarks/bench_view.py); `_run_shipped` runs a shipped method with the plain oracle and `_records` reads a run's
records (the program and browser tests).
"""

from __future__ import annotations

import random
import zlib
from pathlib import Path
from typing import Any, Sequence

from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.planning.planner import optimal_plan
from ip_runtime.run.job import run
from support.configs import PAPER_METHODS, composed
from support.scripted import Oracle, oracle_for, scripted_lm

PAPER_DOMAINS = ("blocksworld", "ballmoving", "cooking")


MODES = ("ok", "wrong_state", "false_accept", "bad_translation")
# A weak model at the paper's scale (benchmarks/bench_view.py): most episodes go wrong, and a wrong one errs
# in 1, 3, 6 or every one of the 11 planning passes the refinement budget allows.
PAPER_RATES = {"wrong_state": 0.9, "false_accept": 0.05, "bad_translation": 0.03}
PAPER_PASSES = {1: 0.05, 3: 0.15, 6: 0.2, 11: 0.6}


class Flawed:
    """The Oracle with deterministic mistakes, chosen per episode (at its translation call):

    - ``wrong_state``: the second planning step of the first pass claims a state with an atom missing; the
      validator catches it, the planner gets feedback and re-plans;
    - ``false_accept``: the same mistake, but the validator accepts it (a false accept);
    - ``bad_translation``: the translated goal misses an atom (so the plan may not reach the true goal);
    - ``ok``: none.

    `modes` cycles through the given modes episode by episode; without it each episode draws its mode from
    `rates` (mode -> probability, the rest ``ok``), seeded by the task text.

    `passes` (number of passes -> probability), when given, makes ``wrong_state`` a model that errs in the
    first k planning passes (k drawn per episode; a k beyond the refinement budget never gets the plan
    right), each time at a step drawn along the reference plan rather than at the second step: the cost of
    a weak model, which re-plans most of a plan each time; the mistake is a wrong claimed state or an
    action that is not applicable (the last one repeated), which an external validator catches too.
    """

    def __init__(self, oracle: Oracle, modes: Sequence[str] | None = None, rates: dict[str, float] | None = None,
                 passes: dict[int, float] | None = None) -> None:
        self.oracle = oracle
        self.modes = list(modes) if modes else None
        self.rates = rates or {"wrong_state": 0.4, "false_accept": 0.15, "bad_translation": 0.1}
        self.passes = passes
        self.count = 0
        self.mode = "ok"
        self.plans = 0
        self.pass_no = 0
        self.flaws: dict[int, tuple[int, str]] = {}  # planning pass -> (1-based step, "state" | "action")

    def _draw(self, text: str) -> str:
        if self.modes:
            return self.modes[(self.count - 1) % len(self.modes)]
        u = random.Random(zlib.crc32(text.encode())).random()
        for mode, p in self.rates.items():
            if u < p:
                return mode
            u -= p
        return "ok"

    def _flaws(self, text: str) -> dict[int, tuple[int, str]]:
        if self.passes is None or self.mode != "wrong_state":
            return {1: (2, "state")}  # the second step of the first pass claims a wrong state
        rng = random.Random(zlib.crc32(text.encode()) ^ 0x5EED)
        k = rng.choices(list(self.passes), weights=list(self.passes.values()))[0]
        task = self.oracle.tasks.get(text)
        length = len(optimal_plan(task)) if task is not None else 2
        return {p: (rng.randint(2, max(2, length)), rng.choice(("state", "action"))) for p in range(1, k + 1)}

    def __call__(self, step: str, x: dict[str, Any]) -> dict[str, Any] | str:
        try:
            out = self.oracle(step, x)
        except Exception:  # planning from a state a mistake made impossible: give up, as a model would
            if step not in ("plan_next", "replan_next"):
                raise
            return {"action": "(done)", "next_state": x["current_state"]}
        if step == "translate":
            self.count += 1
            self.mode, self.plans, self.pass_no = self._draw(x["task"]), 0, 0
            self.flaws = self._flaws(x["task"]) if self.mode in ("wrong_state", "false_accept") else {}
            if self.mode == "bad_translation" and len(out["goal"]) > 1:
                out = {**out, "goal": out["goal"][:-1]}
            return out
        if step in ("plan_next", "replan_next"):
            self.plans += 1
            done = x.get("previous_actions") or []
            if not done:  # a pass starts from scratch
                self.pass_no += 1
            at, kind = self.flaws.get(self.pass_no, (0, ""))
            if at == len(done) + 1:
                if kind == "action" and done and out["action"] != "(done)":  # an action that is not applicable
                    out = {"action": done[-1], "next_state": out["next_state"]}
                elif out["next_state"]:
                    out = {**out, "next_state": out["next_state"][:-1]}
            return out
        if self.mode == "false_accept" and isinstance(out, dict):
            if "state_correct" in out:
                out = {**out, "state_correct": True}
            if "difference" in out:
                out = {**out, "difference": []}
            if "feasible" in out:
                out = {**out, "feasible": True, "reason": "ok"}
        return out


def make_run(run_dir: Path, domain: str = "blocksworld", n: int = 3, count: int = 3, method: str = "inverse_prompt",
             extra: Sequence[str] = (), modes: Sequence[str] | None = None, rates: dict[str, float] | None = None,
             passes: dict[int, float] | None = None):
    """One real run into `run_dir` with the flawed oracle; returns the runner's summary."""
    dom = load_domain(domain)
    oracle = oracle_for(dom, generate(dom, n, count, 0))
    flawed = Flawed(oracle, modes, rates, passes)
    cfg = composed([f"domain={domain}", f"n={n}", f"count={count}", f"method={method}", f"run_dir={run_dir}",
                    "progress=false", *extra])
    return run(cfg, lm_factory=lambda writer: scripted_lm(flawed, writer)[0])


def make_sweep(root: Path, domains: Sequence[str] = PAPER_DOMAINS, ns: Sequence[int] = (3, 4), count: int = 20,
               methods: Sequence[str] = PAPER_METHODS, rates: dict[str, float] | None = None,
               passes: dict[int, float] | None = None) -> list[Path]:
    """A Hydra-sweep-shaped folder (one numbered job directory per combination) of real runs."""
    dirs = []
    k = 0
    for domain in domains:
        for n in ns:
            for method in methods:
                d = root / str(k)
                if not (d / "summary.json").is_file():  # a finished job is kept (the sweep is resumable)
                    make_run(d, domain, n, count, method, rates=rates, passes=passes)
                dirs.append(d)
                k += 1
    return dirs


def _run_shipped(tmp_path, name: str, domain: str = "blocksworld", count: int = 1):
    from ip_runtime.run.job import run
    from support.scripted import oracle_factory

    run_dir = tmp_path / f"{name}-{domain}"
    run(composed([f"method={name}", f"domain={domain}", f"count={count}", f"run_dir={run_dir}", "progress=false",
                  "max_refinements=1"]), lm_factory=oracle_factory(domain, n=3, count=count))
    return run_dir

# ------------------------------------------------------------------------------- runs, records and the viewer
def _records(run_dir):
    from ip_runtime.records.episode import read_jsonl

    return list(read_jsonl(run_dir / "episodes.jsonl"))
