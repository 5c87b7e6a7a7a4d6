"""`ip_runtime.core.progress`: plain lines at every episode end with the figures, a heartbeat counting a running
episode's calls (not counted twice when it ends), a bar on a terminal, nothing when disabled, and `format_duration`."""

from __future__ import annotations

import io
import os
import re
import time
from types import SimpleNamespace

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.core.progress import Progress, format_duration
from ip_runtime.lm import UsageMeter


class Tty(io.StringIO):
    def isatty(self) -> bool:
        return True

def rec(pid: str, success: bool, calls: int, tokens: int) -> SimpleNamespace:
    return SimpleNamespace(problem_id=pid, success=success, lm_calls=calls, prompt_tokens=tokens, completion_tokens=0)

def test_plain_lines_at_every_episode_end_with_the_figures() -> None:
    out = io.StringIO()
    p = Progress(3, 1, "inverse_prompt blocksworld n=3", stream=out, heartbeat_s=3600)
    p.episode_done(rec("p02", True, 10, 1000))
    p.episode_done(rec("p03", False, 5, 500))
    p.close()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("ip-run: inverse_prompt blocksworld n=3: 1/3 episodes, 0 solved")
    assert "2/3 episodes, 1 solved, 10 LM calls, 1,000 tokens" in lines[1] and "(episode p02 solved)" in lines[1]
    assert "3/3 episodes, 1 solved, 15 LM calls, 1,500 tokens" in lines[2] and "ETA 0s" in lines[2]
    assert lines[-1].endswith("(finished)") and len(lines) == 4
    assert "\r" not in out.getvalue()

def test_heartbeat_counts_the_calls_of_a_running_episode() -> None:
    out = io.StringIO()
    p = Progress(2, 0, "x", stream=out, heartbeat_s=0.05)
    meter = UsageMeter()
    p.watch(meter)
    meter.add(prompt_tokens=300, completion_tokens=20)
    meter.add(prompt_tokens=300, completion_tokens=20)
    deadline = time.monotonic() + 120  # bounds a broken heartbeat only: the wait ends at the first beat
    while "2 LM calls" not in out.getvalue() and time.monotonic() < deadline:
        time.sleep(0.02)
    p.episode_done(rec("p01", False, 2, 640), meter)
    p.close()
    text = out.getvalue()
    assert "0/2 episodes, 0 solved, 2 LM calls, 640 tokens" in text  # a heartbeat before the episode ended
    assert "1/2 episodes, 0 solved, 2 LM calls, 640 tokens" in text  # the finished meter is not counted twice

def test_a_terminal_gets_a_bar() -> None:
    out = Tty()
    p = Progress(2, 0, "inverse_prompt blocksworld n=3", stream=out)
    p.episode_done(rec("p01", True, 7, 700))
    p.close()
    text = out.getvalue()
    assert "\r" in text and "inverse_prompt blocksworld n=3" in text
    assert re.search(r"1/2 .*solved 1, 7 calls, 700 tokens", text), text
    assert "ip-run:" not in text  # no plain lines in a terminal

def test_disabled_writes_nothing() -> None:
    out = io.StringIO()
    p = Progress(1, 0, stream=out, enabled=False)
    p.episode_done(rec("p01", True, 1, 1))
    p.close()
    assert out.getvalue() == ""

def test_durations() -> None:
    assert [format_duration(x) for x in (None, 4.4, 75, 3725)] == ["?", "4s", "1m15s", "1h02m"]
