"""`ip_runtime.sim.plans`: fuzzed plan files give `read_plan` actions of the domain or a one-line InputError, never
another exception, and a megabytes-long bad action name gives a short error naming the file and line."""

from __future__ import annotations

import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
from hypothesis import given

from ip_runtime.core.errors import MAX_MESSAGE, InputError
from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.sim.plans import read_plan

# hypothesis's profiles (ci, long: $IP_FUZZ_PROFILE) are registered and loaded by support.fuzzing
from support.fuzzing import _file, _one_line, _task, inputs


@given(inputs("plan"))
def test_plan_reader(data: bytes) -> None:
    try:
        plan = read_plan(_task, _file("p01.plan", data))
    except InputError as exc:
        _one_line(exc)
    else:
        assert all(a.name in _task.domain.schemas for a in plan)


# ------------------------------------------------------------------------------ 6. bounded error text
def test_a_megabytes_long_action_name_gives_a_short_error() -> None:
    """main: a 50 MB name gave a 100 MB one-line error (5 MB here, to keep the test quick)."""
    from ip_runtime.sim.plans import parse_plan

    domain = load_domain("blocksworld")
    task = generate(domain, 3, 1, 0)[0].task(domain)
    name = "x" * 5_000_000
    with pytest.raises(InputError) as exc:
        parse_plan(task, f"(pickup b1)\n({name} b1)\n", source="big.plan")
    msg = str(exc.value)
    assert len(msg) <= MAX_MESSAGE and msg.startswith("big.plan:2: ") and "…(" in msg and "chars)" in msg
    assert "(5000002 chars)" in msg  # the quoted "(xxx…" with its parentheses
