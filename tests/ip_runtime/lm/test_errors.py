"""`ip_runtime.lm.errors`: `is_infrastructure` tells the failures of the way to the model (timeouts, rate limits,
refused or reset connections, also down an exception chain) from results (a bad request, a replay miss, a config error,
a step failure, a parse error, a bug)."""

from __future__ import annotations

import os

import pytest
from support.netutil import NO_LOOPBACK, loopback_ok

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.lm.errors import is_infrastructure  # noqa: E402


@pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)
def test_what_is_an_infrastructure_error() -> None:
    from dspy.utils.exceptions import (
        AdapterParseError,
        LMInvalidRequestError,
        LMRateLimitError,
        LMTimeoutError,
    )

    from ip_runtime.lm.errors import LMConfigError, ReplayMissError
    from pipelines.steps import StepFailure

    def chained(outer: BaseException, inner: BaseException) -> BaseException:
        outer.__cause__ = inner
        return outer

    assert is_infrastructure(LMTimeoutError("slow"))
    assert is_infrastructure(LMRateLimitError("429"))
    assert is_infrastructure(ConnectionRefusedError("refused"))
    assert is_infrastructure(chained(RuntimeError("wrapped"), ConnectionResetError("reset")))
    assert not is_infrastructure(LMInvalidRequestError("400: bad request"))
    assert not is_infrastructure(ReplayMissError("not in the recording"))
    assert not is_infrastructure(LMConfigError("no key"))
    assert not is_infrastructure(StepFailure("plan_next", "the answer could not be read"))
    assert not is_infrastructure(ValueError("a bug"))
    assert not is_infrastructure(AdapterParseError.__new__(AdapterParseError))
