"""Errors of the model layer. Each message says what to change."""

from __future__ import annotations

from dspy.utils.exceptions import LMError

from ip_runtime.errors import InputError


class LMConfigError(InputError, ValueError):
    """The `lm` config cannot be turned into a working model (missing key, bad value, unknown name).

    Raised by `build_lm` before any model is loaded or any request is sent; command-line entry points
    report it as bad input (exit code 2).
    """


class TemperatureError(LMConfigError):
    """A call asked for a temperature the provider refuses; it is never clamped silently."""


class ReplayMissError(LMError):
    """`lm=replay` got a request that the recording does not contain.

    A `dspy` LMError subclass so DSPy passes it through unchanged and never retries it.
    """

    default_code = "replay_miss"
