"""`ip_runtime.core.errors`: `clip` and `quote` shorten long values and give their length, and `bound_message` keeps a
message to one line of bounded length, idempotently."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.core.errors import MAX_MESSAGE, bound_message, clip, quote


def test_message_helpers() -> None:
    assert clip("abc") == "abc" and clip("a" * 300) == "a" * 200 + "…(300 chars)"
    assert quote("ab") == "'ab'" and quote("b" * 201) == repr("b" * 200) + "…(201 chars)"
    once = bound_message("x " + "y" * 10_000 + " z\nsecond line")
    assert once == bound_message(once)  # idempotent: a re-raised message keeps its figures
    assert "\n" not in once and "…(10000 chars)" in once
    assert len(bound_message("word " * 100_000)) <= MAX_MESSAGE + 40
