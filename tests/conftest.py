"""Fixtures and tiers shared by every test; the helpers behind them are in tests/support/ (importable by
helpers that run at collection time, e.g. ``@pytest.mark.parametrize("method", METHODS)``, and by benchmarks).

Tiers, by what a test needs (markers registered in pyproject.toml):

- ``model``: a real language model, the embedded SmolLM2 through llama.cpp or a served llama-cpp-python;
- ``subprocess``: processes of its own: the project's commands, a server, a launcher (Submitit, joblib, Ray);
- ``browser``: a headless Chromium;
- ``slow``: in-process and scripted, but long (sweeps of hundreds of configs, property tests over corpora);
- ``fast``: every other test (in-process, scripted engines), marked here at collection:
  ``pytest -m fast`` is the tier for development.

``--no-unexpected-skips`` (or ``IP_TESTS_NO_SKIPS=1``, which .ci/run sets: there everything is installed)
fails the session when a test was skipped, listing each with its reason.

Fixtures:

- ``composed``: `support.configs.composed`, a config of conf/ composed with overrides, Hydra's global state
  cleared before and after;
- ``methods``: every method shipped in conf/method/ (`support.configs.METHODS`);
- ``oracle_for``: `support.scripted.oracle_for`, the simulator's answers to every step for given problems;
- ``up_env``: unified-planning's environment, set up once (no credits banner, PDDL's naming rules);
- ``chromium``: the path of a headless Chromium, or the test is skipped saying it is missing;
- ``llama_server``: one real llama-cpp-python server (the shipped SmolLM2 GGUF, 1 thread, a RAM prompt cache,
  127.0.0.1) for the session, stopped however it ends; its tests carry ``xdist_group("llama_server")`` so that parallel
  workers share it rather than start one each.

A fixture is named as the support function it hands out, so a test body reads the same either way.

Every test runs offline: litellm reads its bundled cost map, never the network.
"""

from __future__ import annotations

import os
from typing import Any, Callable

import pytest

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
# Under pytest-xdist, every worker may run the embedded model at once: each takes its share of the cores
# (1 thread on 2 cores with -n 2), never more, since llama.cpp's threads spin when they outnumber the cores.
if os.environ.get("PYTEST_XDIST_WORKER_COUNT"):
    os.environ.setdefault("IP_EMBEDDED_JOBS", os.environ["PYTEST_XDIST_WORKER_COUNT"])

TIERS = ("model", "subprocess", "browser", "slow")


def pytest_addoption(parser: pytest.Parser) -> None:
    parser.addoption("--no-unexpected-skips", action="store_true",
                     help="fail the session if any test was skipped (where every tool is installed: CI)")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Every test of no other tier is `fast`; the tiers that hold the longest tests run first, so parallel
    workers do not wait on one long test at the end."""
    rank = {"model": 0, "browser": 1, "subprocess": 2, "slow": 3}
    for item in items:
        if not any(item.get_closest_marker(t) for t in TIERS):
            item.add_marker(pytest.mark.fast)
    items.sort(key=lambda it: min([rank[t] for t in TIERS if it.get_closest_marker(t)] or [4]))


_SKIPPED: list[tuple[str, str]] = []


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.skipped and not hasattr(report, "wasxfail"):
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        _SKIPPED.append((report.nodeid, reason))


def _no_skips(config: pytest.Config) -> bool:
    return bool(config.getoption("--no-unexpected-skips")) or os.environ.get("IP_TESTS_NO_SKIPS") == "1"


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    if hasattr(session.config, "workerinput") or not _no_skips(session.config):
        return
    if _SKIPPED and exitstatus == 0:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    if _no_skips(config) and _SKIPPED:
        terminalreporter.section("unexpected skips (--no-unexpected-skips)")
        for nodeid, reason in _SKIPPED:
            terminalreporter.write_line(f"{nodeid}: {reason}")


@pytest.fixture
def composed() -> Callable[..., Any]:
    """``composed(overrides, name="config", hydra=False)``: a composed config of conf/."""
    from support.configs import composed

    return composed


@pytest.fixture
def methods() -> list[str]:
    from support.configs import METHODS

    return list(METHODS)


@pytest.fixture
def oracle_for() -> Callable[..., Any]:
    """``oracle_for(domain, problems)``: the simulator-backed answers for these problems."""
    from support.scripted import oracle_for

    return oracle_for


@pytest.fixture(scope="session")
def up_env() -> Any:
    from support.planning import up_env

    return up_env()


@pytest.fixture(scope="session")
def chromium() -> str:
    """Debian's headless Chromium; a test that needs it is skipped, with the reason, where it is missing."""
    from support.browser import CHROMIUM, NO_CHROMIUM

    if CHROMIUM is None:
        pytest.skip(NO_CHROMIUM)
    return CHROMIUM


@pytest.fixture(scope="session")
def llama_server() -> Any:
    from support.loopback import LlamaCppServer

    # its RAM cache keeps evaluated prompts, as a deployment serving repeated prompts would: the tests' later
    # episodes of the same prompts are answered without evaluating them again
    srv = LlamaCppServer(n_threads=1, ready_s=900, cache_bytes=2 << 30)  # 900 s bounds a hang
    srv.start()  # raises with the server's output if it does not come up (and stops it)
    try:
        yield srv
    finally:
        srv.stop()
