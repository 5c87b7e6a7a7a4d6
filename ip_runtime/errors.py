"""Exceptions shared by the runtime.

`InputError` is for anything a user handed us that is wrong (a file, a field, a value). Command-line
entry points turn it into a one-line message and exit code 2; library code only raises it.
"""

from __future__ import annotations

__all__ = ["IPError", "InputError"]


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
        super().__init__(f"{where}{message}")
