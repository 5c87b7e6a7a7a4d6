"""Progress of an `ip-run` job that people can see, in a terminal or in a log file.

- stderr is a terminal: a tqdm bar (episodes done / planned, solved so far, LM calls, tokens, ETA),
  refreshed every few seconds while an episode runs, so the call count moves during a long episode;
- otherwise (redirected to a file, a Slurm log, CI): one plain line at the end of every episode and at
  least every `HEARTBEAT_S` seconds in between.

The runner hooks in with three calls: `Progress(...)` before the episodes, `watch(meter)` with each
episode's `UsageMeter` (so calls count while the episode runs) and `episode_done(record)` after it;
`close()` at the end.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import Any, TextIO

__all__ = ["Progress", "HEARTBEAT_S", "format_duration"]

HEARTBEAT_S = 30.0  # the longest silence of a job whose stderr is not a terminal
BAR_REFRESH_S = 2.0  # how often the bar's call and token counts move during an episode


def format_duration(seconds: float | None) -> str:
    if seconds is None:
        return "?"
    s = int(round(seconds))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{s % 3600 // 60:02d}m"


class Progress:
    """Counts finished episodes (solved, calls, tokens) and the calls of those still running.

    Args:
        total: episodes planned in this job, those already done included.
        done: episodes already done when the job started (a resumed run); they count as done, not in
            the solved/calls figures or the ETA, which are about this job's work.
        desc: what the job is, e.g. "inverse_prompt blocksworld n=3".
        enabled: False: nothing is shown.
        stream: where to write (default: stderr); a terminal gets the bar.
        heartbeat_s: seconds between plain lines when the stream is not a terminal.
    """

    def __init__(self, total: int, done: int = 0, desc: str = "", *, enabled: bool = True,
                 stream: TextIO | None = None, heartbeat_s: float = HEARTBEAT_S, prog: str = "ip-run",
                 unit: str = "episodes", good: str = "solved", line_per_item: bool = True) -> None:
        # prog, unit, good: how lines name the job, its items and the good ones (ip-verify: plans, agreed);
        # line_per_item False: no line per finished item, only the heartbeat's (thousands of quick items)
        self.prog, self.unit, self.good, self.line_per_item = prog, unit, good, line_per_item
        self.total = total
        self.initial = done
        self.done = done
        self.desc = desc
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.solved = 0
        self.calls = 0
        self.tokens = 0
        self.started = time.monotonic()
        self._lock = threading.Lock()
        self._live: list[Any] = []  # UsageMeters of running episodes
        self._stop = threading.Event()
        self._bar = None
        self._thread: threading.Thread | None = None
        self._closed = False
        self.tty = bool(enabled and _isatty(self.stream))
        if not enabled:
            return
        if self.tty:
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=done, desc=desc, unit="ep" if unit == "episodes" else unit, file=self.stream, dynamic_ncols=True)
            self._bar.set_postfix_str(self._postfix(), refresh=True)
            interval = BAR_REFRESH_S
        else:
            self._line("started")
            interval = heartbeat_s
        self._thread = threading.Thread(target=self._beat, args=(interval,), name="ip-progress", daemon=True)
        self._thread.start()

    # ---- the runner's hooks
    def watch(self, meter: Any) -> None:
        """Count the calls of a running episode (a `UsageMeter`) until its `episode_done`."""
        with self._lock:
            self._live.append(meter)

    def episode_done(self, record: Any, meter: Any = None) -> None:
        """An episode ended: count its record (success, lm_calls, tokens) and stop watching its meter."""
        with self._lock:
            if meter is not None and meter in self._live:
                self._live.remove(meter)
            elif self._live:
                self._live.pop(0)
            self.done += 1
            self.solved += bool(getattr(record, "success", False))
            self.calls += int(getattr(record, "lm_calls", 0) or 0)
            self.tokens += int(getattr(record, "prompt_tokens", 0) or 0) + int(getattr(record, "completion_tokens", 0) or 0)
        if not self.enabled:
            return
        if self._bar is not None:
            with self._lock:
                postfix = self._postfix_locked()
            self._bar.set_postfix_str(postfix, refresh=False)
            self._bar.update(1)
        elif self.line_per_item and self.unit == "episodes":
            self._line(f"episode {getattr(record, 'problem_id', '?')} "
                       f"{'solved' if getattr(record, 'success', False) else 'failed'}")
        elif self.line_per_item:
            self._line(f"{self.unit.rstrip('s')} {getattr(record, 'problem_id', '?')}: "
                       f"{self.good if getattr(record, 'success', False) else 'not ' + self.good}")

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.enabled:
            self._line("finished")

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ---- figures
    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            return self._snapshot_locked()

    def _snapshot_locked(self) -> dict[str, Any]:
        calls, tokens = self.calls, self.tokens
        for meter in self._live:
            u = meter.as_dict()
            calls += u["lm_calls"]
            tokens += u["prompt_tokens"] + u["completion_tokens"]
        elapsed = time.monotonic() - self.started
        ran = self.done - self.initial
        remaining = self.total - self.done
        eta = elapsed / ran * remaining if ran > 0 else (0.0 if remaining <= 0 else None)
        return {"done": self.done, "total": self.total, "solved": self.solved, "calls": calls, "tokens": tokens,
                "elapsed_s": elapsed, "eta_s": eta}

    def _postfix(self) -> str:
        with self._lock:
            return self._postfix_locked()

    def _postfix_locked(self) -> str:
        s = self._snapshot_locked()
        return f"{self.good} {s['solved']}, {s['calls']:,} calls, {s['tokens']:,} tokens"

    def line(self, event: str = "") -> str:
        s = self.snapshot()
        head = f"{self.prog}: {self.desc}: " if self.desc else f"{self.prog}: "
        text = (f"{head}{s['done']}/{s['total']} {self.unit}, {s['solved']} {self.good}, {s['calls']:,} LM calls, "
                f"{s['tokens']:,} tokens, {format_duration(s['elapsed_s'])} elapsed, ETA {format_duration(s['eta_s'])}")
        return f"{text} ({event})" if event else text

    # ---- output
    def _line(self, event: str = "") -> None:
        text = self.line(event)
        with self._lock:
            try:
                self.stream.write(text + "\n")
                self.stream.flush()
            except (OSError, ValueError):  # a closed or broken stream must not end the run
                pass

    def _beat(self, interval: float) -> None:
        while not self._stop.wait(interval):
            if self._bar is not None:
                self._bar.set_postfix_str(self._postfix(), refresh=True)
            else:
                self._line()


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False
