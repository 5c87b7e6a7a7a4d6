"""Fast Downward, the classical planner behind reference plans and LLM+P (`up-fast-downward` ships it built).

    result = fd_plan(domain_text, problem_text, time_limit_s=30, alias="lama-first")
    result.status     # solved | unsolvable | timeout | error
    result.plan       # ["(pick ball1 room1 left)", ...] when solved
    result.cost       # the plan file's "; cost = N" (None when not solved)

The driver (`<site-packages>/up_fast_downward/downward/fast-downward.py`) runs as a child process of this
Python, in a temporary directory that is removed afterwards whatever happens (plan, translator output,
logs), in a process group of its own: when the time limit passes (measured on the wall clock; Fast
Downward's own `--overall-time-limit` counts CPU time, which a busy machine stretches), the whole group is
killed. Every failure is one line (`message`), never a traceback. Fast Downward is GPL-3.0; it runs as a
separate program, never imported.
"""

from __future__ import annotations

import functools
import importlib.util
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["FDResult", "fd_driver", "fd_version", "fd_available", "fd_plan", "stop_all", "DEFAULT_ALIAS",
           "OPTIMAL_ALIAS"]

_RUNNING: set[subprocess.Popen] = set()  # planners under way, in any thread (stop_all)
_LOCK = threading.Lock()

DEFAULT_ALIAS = "lama-first"  # satisficing: LAMA's first plan, quickly
OPTIMAL_ALIAS = "seq-opt-lmcut"  # optimal: A* with the LM-cut heuristic
GRACE_S = 2.0  # wall-clock slack past the limit before the process group is killed
MAX_MESSAGE = 240

# Fast Downward's exit codes (driver/returncodes.py)
_PLAN_FOUND = {0, 1, 2, 3}  # 1-3: a plan was found, then an anytime search ran out of memory or time
_UNSOLVABLE = {10, 11}  # proved unsolvable by the translator or the search
_INCOMPLETE = 12  # the search space was exhausted by an incomplete search: no plan, no proof
_OUT_OF_TIME = {21, 23, 24, 256 - signal.SIGXCPU, -signal.SIGXCPU}  # also a component killed by its CPU limit
_OUT_OF_MEMORY = {20, 22}


@dataclass(frozen=True)
class FDResult:
    status: str  # solved | unsolvable | timeout | error
    plan: tuple[str, ...] | None = None  # the plan's actions, as Fast Downward writes them (lower case)
    cost: float | None = None
    seconds: float = 0.0  # wall clock, start to end of the driver
    alias: str = DEFAULT_ALIAS
    version: str = ""
    message: str = ""  # one line: why there is no plan
    exit_code: int | None = None
    extra: dict = field(default_factory=dict)

    @property
    def planner(self) -> str:
        """``fast-downward 26.6 lama-first``: what produced the plan."""
        return f"fast-downward {self.version or '?'} {self.alias}"


@functools.lru_cache(maxsize=1)
def fd_driver() -> Path | None:
    """The driver script of the installed `up-fast-downward`, or None when it is not installed."""
    try:
        spec = importlib.util.find_spec("up_fast_downward")
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    for loc in spec.submodule_search_locations:
        driver = Path(loc) / "downward" / "fast-downward.py"
        if driver.is_file():
            return driver
    return None


def fd_available() -> bool:
    return fd_driver() is not None


@functools.lru_cache(maxsize=1)
def fd_version() -> str:
    """The release of the installed Fast Downward (``26.6``), read from its driver without importing it."""
    driver = fd_driver()
    if driver is None:
        return ""
    try:
        text = (driver.parent / "driver" / "version.py").read_text(encoding="utf-8")
    except OSError:
        return ""
    m = re.search(r"__version__\s*=\s*['\"]([^'\"]+)['\"]", text)
    return m.group(1) if m else ""


def fd_plan(domain_text: str, problem_text: str, *, time_limit_s: float, alias: str = DEFAULT_ALIAS,
            driver: Path | None = None) -> FDResult:
    """Plan with Fast Downward on PDDL text; see the module docstring. Never raises for a planner failure
    (the status says it); raises only KeyboardInterrupt, after killing the planner."""
    driver = driver or fd_driver()
    version = fd_version() if driver == fd_driver() else ""
    if driver is None:
        return FDResult("error", alias=alias, message="Fast Downward is not installed (pip install up-fast-downward)")
    # Fast Downward's own limit (CPU seconds, split between translator and search) is a backstop one second
    # past ours; the wall clock below is the limit that counts
    limit = math.ceil(time_limit_s) + 1
    tmp = Path(tempfile.mkdtemp(prefix="ip-fd-"))
    started = time.perf_counter()
    try:
        (tmp / "domain.pddl").write_text(domain_text, encoding="utf-8")
        (tmp / "problem.pddl").write_text(problem_text, encoding="utf-8")
        cmd = [sys.executable, str(driver), "--plan-file", str(tmp / "plan"), "--overall-time-limit", f"{limit}s",
               "--alias", alias, str(tmp / "domain.pddl"), str(tmp / "problem.pddl")]
        with open(tmp / "log", "wb") as log:
            proc = subprocess.Popen(cmd, cwd=tmp, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                    start_new_session=True)
            with _LOCK:
                _RUNNING.add(proc)
            try:
                code = proc.wait(timeout=time_limit_s + GRACE_S)
            except subprocess.TimeoutExpired:
                _kill_group(proc)
                return FDResult("timeout", alias=alias, version=version, seconds=_since(started),
                                message=f"fast-downward: no plan within {time_limit_s:g} s (planner.time_limit_s)")
            except BaseException:  # Ctrl-C: the planner goes with us
                _kill_group(proc)
                raise
            finally:
                with _LOCK:
                    _RUNNING.discard(proc)
        seconds = _since(started)
        if code in _PLAN_FOUND:
            plan_file = _last_plan(tmp)
            if plan_file is None:
                return FDResult("error", alias=alias, version=version, seconds=seconds, exit_code=code,
                                message=f"fast-downward: exit code {code} but no plan file")
            actions, cost = _read_plan(plan_file.read_text(encoding="utf-8", errors="replace"))
            return FDResult("solved", tuple(actions), cost, seconds, alias, version, exit_code=code)
        why = _why(tmp / "log")
        if code in _UNSOLVABLE:
            return FDResult("unsolvable", alias=alias, version=version, seconds=seconds, exit_code=code,
                            message="fast-downward: the problem is unsolvable (proved)")
        if code in _OUT_OF_TIME:
            return FDResult("timeout", alias=alias, version=version, seconds=seconds, exit_code=code,
                            message=f"fast-downward: no plan within {time_limit_s:g} s (planner.time_limit_s)")
        if code == _INCOMPLETE:
            what = "search gave up without a plan or a proof (incomplete search)"
        elif code in _OUT_OF_MEMORY:
            what = "out of memory"
        elif code == -signal.SIGKILL:
            what = "stopped (killed)"
        else:
            what = f"exit code {code}"
        return FDResult("error", alias=alias, version=version, seconds=seconds, exit_code=code,
                        message=_clip(f"fast-downward: {what}" + (f": {why}" if why else "")))
    except OSError as exc:
        return FDResult("error", alias=alias, version=version, seconds=_since(started),
                        message=_clip(f"fast-downward: cannot run: {exc}"))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def stop_all() -> None:
    """Kill every planner under way (their own sessions do not see the terminal's Ctrl-C): for a caller that
    runs several in threads and is interrupted."""
    with _LOCK:
        running = list(_RUNNING)
    for proc in running:
        if proc.poll() is None:
            _kill_group(proc)


def _since(t: float) -> float:
    return round(time.perf_counter() - t, 3)


def _kill_group(proc: subprocess.Popen) -> None:
    """Kill the driver's process group (driver, translator, search) while the driver is not yet reaped, so
    the group id is still ours."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:  # pragma: no cover - SIGKILL is not refused
        pass
    # SIGKILL is delivered at once but acted on when the process next runs: return only when no member
    # of the group is still alive (a zombie waiting to be reaped by init is not), at most 5 s
    deadline = time.monotonic() + 5
    while _alive_in_group(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.02)


def _alive_in_group(pgid: int) -> bool:
    try:
        pids = [p for p in os.listdir("/proc") if p.isdigit()]
    except OSError:  # no /proc: SIGKILL has to do
        return False
    for pid in pids:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()  # after "pid (comm) ": state ppid pgrp ...
        if len(fields) > 2 and fields[2] == str(pgid) and fields[0] not in ("Z", "X"):
            return True
    return False


def _last_plan(tmp: Path) -> Path | None:
    """``plan``, or the last of an anytime search's ``plan.1``, ``plan.2``, ... (the best one)."""
    if (tmp / "plan").is_file():
        return tmp / "plan"
    numbered = sorted((p for p in tmp.glob("plan.*") if p.suffix[1:].isdigit()), key=lambda p: int(p.suffix[1:]))
    return numbered[-1] if numbered else None


_COST = re.compile(r";\s*cost\s*=\s*([0-9.]+)")


def _read_plan(text: str) -> tuple[list[str], float | None]:
    actions, cost = [], None
    for line in text.splitlines():
        line = line.strip()
        if line.startswith(";"):
            m = _COST.match(line)
            if m:
                value = float(m.group(1))
                cost = int(value) if value.is_integer() else value
            continue
        if line:
            actions.append(line)
    return actions, cost


_NOISE = re.compile(r"^(INFO|WARNING|\[t=|Parsing|\s*->|translate exit code|search exit code|Driver aborting|"
                    r"Command exited|Remove intermediate)", re.I)


def _why(log: Path) -> str:
    """The lines of the planner's log that explain a failure (its last non-progress lines), as one line."""
    try:
        lines = log.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return ""
    keep = [ln.strip() for ln in lines if ln.strip() and not _NOISE.match(ln.strip())]
    return " ".join(keep[-3:])


def _clip(text: str) -> str:
    text = " ".join(text.split())
    return text if len(text) <= MAX_MESSAGE else text[: MAX_MESSAGE - 1] + "…"
