"""Exceptions shared by the runtime.

`InputError` is for anything a user handed us that is wrong (a file, a field, a value). Command-line
entry points turn it into a one-line message and exit code 2; library code only raises it.
`OutputError` is the same for a path we must write and cannot (a full disk, a file where a folder
should be, a read-only place).

Messages quote user input, which can be anything: a 50 MB action name, a binary file's first line. Every
`InputError` message is bounded (`bound_message`): one line, any run of more than `MAX_QUOTE`
non-blank characters cut to `MAX_QUOTE` with an ellipsis and its length, the whole at most
`MAX_MESSAGE` characters. `clip` and `quote` do the same for one value where a message is built.
"""

from __future__ import annotations

import errno
import os
import re

__all__ = ["IPError", "InputError", "OutputError", "clip", "quote", "bound_message", "MAX_QUOTE", "MAX_MESSAGE"]

MAX_QUOTE = 200
MAX_MESSAGE = 2000
_LONG_RUN = re.compile(r"\S{%d,}" % (MAX_QUOTE + 40))  # a clipped run (200 + "…(N chars)") is not clipped again


def clip(text: str, limit: int = MAX_QUOTE) -> str:
    """`text`, or its first `limit` characters, an ellipsis and the full length."""
    text = str(text)
    if len(text) <= limit:
        return text
    return f"{text[:limit]}…({len(text)} chars)"


def quote(value: object, limit: int = MAX_QUOTE) -> str:
    """``repr(value)`` of a string (or ``str`` of anything else) bounded like `clip`."""
    text = value if isinstance(value, str) else str(value)
    if len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}…({len(text)} chars)"


def bound_message(message: str) -> str:
    """One line, long runs clipped, at most `MAX_MESSAGE` characters (head and tail kept)."""
    one = " ".join(str(message).split())
    one = _LONG_RUN.sub(lambda m: clip(m.group(0)), one)
    if len(one) > MAX_MESSAGE:
        head, tail = MAX_MESSAGE * 2 // 3, MAX_MESSAGE // 4
        one = f"{one[:head]} …({len(one) - head - tail} chars)… {one[-tail:]}"
    return one


class IPError(Exception):
    """Base class of the framework's own errors."""


class InputError(IPError):
    """Bad input: the message names the file, field or value and says what is wrong."""

    def __init__(self, message: str, *, source: str | None = None, line: int | None = None) -> None:
        self.source = source
        self.line = line
        where = ""
        if source:
            where = f"{source}"
            if line is not None:
                where += f":{line}"
            where += ": "
        super().__init__(bound_message(f"{where}{message}"))


class OutputError(InputError):
    """A path that must be written cannot be: one line naming it and the reason, exit code 2."""

    @classmethod
    def of(cls, exc: OSError, path: str | os.PathLike[str] | None = None, what: str = "cannot write") -> "OutputError":
        reason = exc.strerror or type(exc).__name__
        where = path if path is not None else exc.filename
        hint = " (free some space, then rerun the same command to resume)" if exc.errno == errno.ENOSPC else ""
        return cls(f"{what}: {reason}{hint}", source=str(where) if where is not None else None)
