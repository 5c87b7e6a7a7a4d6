"""Starting a child process the way a terminal would, for tests that interrupt it: `default_sigint`, a `preexec_fn` that
puts SIGINT back at its default disposition (used by the resume-after-kill tests)."""

from __future__ import annotations

import signal


def default_sigint() -> None:
    """A `preexec_fn` for tests that send SIGINT (a Ctrl-C) to a child: SIGINT at its default disposition.

    A shell that starts a command in the background without job control (``pytest ... &`` in a script,
    ``nohup``, some CI runners) starts it with SIGINT ignored, and every process it starts inherits that:
    the child would ignore the test's Ctrl-C and run to its end (the interrupt tests of test_kill.py and
    test_resume.py failed so, run in the background). A terminal's foreground command has the default,
    which Python turns into KeyboardInterrupt."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
