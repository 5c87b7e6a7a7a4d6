"""Run the real ``ip-run`` entry point with a scripted model, for tests that start, kill and rerun it.

    python tests/run_driver.py [ip-run overrides ...]

Everything is the real command (preflight, Hydra, the run-directory lock, the runner, records, exit
codes) except the model: `build_lm` returns the simulator-backed `Oracle` of tests/fakes.py, which
answers in microseconds, so a run costs what the harness costs. Fault injection through the environment:

- ``DRIVER_DELAY_S``: seconds each model call takes (so a kill can land inside an episode);
- ``DRIVER_DOWN``: every model call fails as if the endpoint were down;
- ``DRIVER_SLOW_WRITE_S``: every record is written in two halves with this pause between them, and
  ``DRIVER_WRITING`` (a path) is created during the pause, so a test can kill the process mid-write;
- ``DRIVER_ENOSPC_AFTER``: the record file refuses writes with ENOSPC after this many records, the
  first refused one short-written (half of it reaches the file): a full disk without a small mount.
"""

from __future__ import annotations

import errno
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _arg(argv: list[str], key: str, default: str) -> str:
    for a in argv:
        if a.startswith(key + "="):
            return a.split("=", 1)[1]
    return default


def _install(argv: list[str]) -> None:
    import ip_runtime.records as records
    import ip_runtime.session as session
    from fakes import Oracle, scripted_lm
    from ip_runtime.domains import load_domain
    from ip_runtime.generators import generate

    domain = load_domain(_arg(argv, "domain", "blocksworld"))
    n, count, seed = (int(_arg(argv, k, d)) for k, d in (("n", "3"), ("count", "2"), ("seed", "0")))
    oracle = Oracle(domain, {p.text: p.task(domain) for p in generate(domain, n, count, seed)})
    delay = float(os.environ.get("DRIVER_DELAY_S", "0"))

    down = os.environ.get("DRIVER_DOWN")

    def answer(step, inputs):
        if delay:
            time.sleep(delay)
        if down:
            raise ConnectionError(f"connection refused ({down})")
        return oracle(step, inputs)

    session.build_lm = lambda cfg, transcript=None, **kw: scripted_lm(answer, transcript)[0]

    slow = float(os.environ.get("DRIVER_SLOW_WRITE_S", "0"))
    marker = os.environ.get("DRIVER_WRITING")
    enospc_after = os.environ.get("DRIVER_ENOSPC_AFTER")
    written = [0]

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
