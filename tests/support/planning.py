"""unified-planning's environment, set up once for every test that asks it for a second opinion."""

from __future__ import annotations

import functools
from typing import Any

__all__ = ["up_env"]


@functools.cache
def up_env() -> Any:
    """unified-planning's global environment, quiet and as permissive about names as PDDL is.

    ``credits_stream = None``: no credits banner on every engine call. ``error_used_name = False``: an action
    and a predicate may share a name, as PDDL allows (tyreworld's ``open``)."""
    from unified_planning.shortcuts import get_environment

    env = get_environment()
    env.credits_stream = None
    env.error_used_name = False
    return env
