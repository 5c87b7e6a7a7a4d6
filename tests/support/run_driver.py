"""Run the real ``ip-run`` entry point with a scripted model, for tests that start, kill and rerun it (the system
tests of one run per directory and of resuming after a kill).

    python tests/support/run_driver.py [ip-run overrides ...]

Everything is the real command (preflight, Hydra, the run-directory lock, the runner, records, exit
codes) except the model: `build_lm` returns the simulator-backed `Oracle` of tests/support/scripted.py,
which answers in microseconds, so a run costs what the harness costs. Fault injection through the environment:

- ``DRIVER_DELAY_S``: seconds each model call takes;
- ``DRIVER_DOWN``: every model call fails as if the endpoint were down;
- ``DRIVER_SLOW_WRITE_S``: every record is written in two halves with this pause between them, and
  ``DRIVER_WRITING`` (a path) is created during the pause;
- ``DRIVER_ENOSPC_AFTER``: the record file refuses writes with ENOSPC after this many records, the
  first refused one short-written (half of it reaches the file): a full disk without a small mount.

Holds, so that a test acts at a known point of the run however busy the machine is (no sleeps, no races):
the process stops at the point and waits there until the test kills it (at most ``HOLD_MAX_S``, then it
fails loudly), after creating ``DRIVER_HELD`` (a path; it names the point, e.g. ``call 3 p02``):

- ``DRIVER_HOLD_CALL=k``: the k-th model call of the process (1-based), before it is answered;
- ``DRIVER_HOLD_PROBLEM=pNN``: the first model call of episode pNN (the records of the episodes before
  it are on disk then, with ``workers=1``);
- ``DRIVER_HOLD_WRITE=j``: the j-th record write, after its first half reached the file (``DRIVER_WRITING``
  is created too): a kill lands in the middle of a write.
"""

from __future__ import annotations

import errno
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the support package
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # the repository


def _arg(argv: list[str], key: str, default: str) -> str:
    for a in argv:
        if a.startswith(key + "="):
            return a.split("=", 1)[1]
    return default


HOLD_MAX_S = 600.0


def _hold(where: str) -> None:
    """Wait here until the test kills the process (SIGINT raises KeyboardInterrupt out of the sleep)."""
    held = os.environ.get("DRIVER_HELD")
    if held:
        tmp = Path(f"{held}.{os.getpid()}.tmp")
        tmp.write_text(where + "\n")
        os.replace(tmp, held)  # the test never reads a half-written marker
    deadline = time.monotonic() + HOLD_MAX_S
    while time.monotonic() < deadline:
        time.sleep(1)
    raise RuntimeError(f"run_driver: held at {where} for {HOLD_MAX_S:.0f} s and never killed")


def _install(argv: list[str]) -> None:
    import ip_runtime.lm.session as session
    import ip_runtime.records.episode as records
    from ip_runtime.domains import load_domain
    from ip_runtime.lm import current_tags
    from ip_runtime.planning.generators import generate
    from support.scripted import oracle_for, scripted_lm

    domain = load_domain(_arg(argv, "domain", "blocksworld"))
    n, count, seed = (int(_arg(argv, k, d)) for k, d in (("n", "3"), ("count", "2"), ("seed", "0")))
    oracle = oracle_for(domain, generate(domain, n, count, seed))
    delay = float(os.environ.get("DRIVER_DELAY_S", "0"))
    down = os.environ.get("DRIVER_DOWN")
    hold_call = int(os.environ.get("DRIVER_HOLD_CALL", "0"))
    hold_problem = os.environ.get("DRIVER_HOLD_PROBLEM")
    calls = [0]

    def answer(step, inputs):
        calls[0] += 1
        problem = current_tags().get("problem_id")
        if calls[0] == hold_call or (hold_problem and problem == hold_problem):
            _hold(f"call {calls[0]} {problem}")
        if delay:
            time.sleep(delay)
        if down:
            raise ConnectionError(f"connection refused ({down})")
        return oracle(step, inputs)

    session.build_lm = lambda cfg, transcript=None, **kw: scripted_lm(answer, transcript)[0]

    slow = float(os.environ.get("DRIVER_SLOW_WRITE_S", "0"))
    marker = os.environ.get("DRIVER_WRITING")
    enospc_after = os.environ.get("DRIVER_ENOSPC_AFTER")
    hold_write = int(os.environ.get("DRIVER_HOLD_WRITE", "0"))
    written = [0]
    writes = [0]  # record writes begun (written: those that reached the file)

    class _OS:
        def __getattr__(self, name):
            return getattr(os, name)

        def write(self, fd, data):
            data = bytes(data)
            if enospc_after is not None and written[0] >= int(enospc_after):
                if written[0] == int(enospc_after):
                    written[0] += 1
                    return os.write(fd, data[: len(data) // 2])  # a short write, then the disk is full
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            writes[0] += 1
            if hold_write and writes[0] == hold_write:
                half = len(data) // 2
                os.write(fd, data[:half])
                if marker:
                    Path(marker).touch()
                _hold(f"write {writes[0]}")
            if slow and len(data) > 2:
                half = len(data) // 2
                os.write(fd, data[:half])
                if marker:
                    Path(marker).touch()
                time.sleep(slow)
                n = os.write(fd, data[half:])
                written[0] += 1
                return half + n
            written[0] += 1
            return os.write(fd, data)

    records.os = _OS()


def main() -> None:
    argv = sys.argv[1:]
    _install(argv)
    from ip_runtime.cli.run import main as ip_run

    sys.argv = ["ip-run", *argv]
    ip_run()


if __name__ == "__main__":
    main()
