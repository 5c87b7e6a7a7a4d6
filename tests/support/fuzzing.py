"""Hypothesis inputs for the fuzz tests of the readers (PDDL domains and problems, plans, domain.yaml, episodes.jsonl)
and of the program's handling of model answers; benchmarks/fuzz_census.py draws from the same strategies. `inputs(kind)`
mixes mutations of real files (`SEEDS`, with PDDL and YAML tokens), random bytes and text; `_file` writes one to a fresh
file under `SCRATCH` (removed after the module); `_one_line` checks that an InputError is one bounded line; `_domain`,
`_problem` and `_task` are a blocksworld task to read against. Importing it registers and loads the Hypothesis profile
named by IP_FUZZ_PROFILE: ``ci`` (the default: 40 examples, derandomised, no shrinking, so that a failure costs no more
time than a pass) or ``long`` (2000 examples)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
from hypothesis import HealthCheck, Phase, settings
from hypothesis import strategies as st

from ip_runtime.core.errors import MAX_MESSAGE, InputError
from ip_runtime.domains import DOMAINS_DIR, load_domain
from ip_runtime.planning.generators import generate

# ci: no shrinking either, so that a failure costs no more time than a pass (the example is printed as found)
settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True, database=None,
                          phases=[Phase.explicit, Phase.generate],
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
settings.register_profile("long", max_examples=2000, deadline=None, database=None,
                          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
settings.load_profile(os.environ.get("IP_FUZZ_PROFILE", "ci"))


SCRATCH = Path(tempfile.mkdtemp(prefix="ip-fuzz-"))

BW = DOMAINS_DIR / "blocksworld"

COOKING = DOMAINS_DIR / "cooking"

_domain = load_domain("blocksworld")

_problem = generate(_domain, 3, 1, 0)[0]

_task = _problem.task(_domain)

# ---------------------------------------------------------------------------------------- JSONL records
def _record_lines() -> list[bytes]:
    from ip_runtime.records.episode import EpisodeRecord

    rec = EpisodeRecord(domain="blocksworld", n=3, problem_id="p01", seed=0, method="no_validator", model="m",
                        success=False, validator_accepted=None, attempts=1, plan=["(pickup b1)"], key="k")
    line = rec.model_dump_json().encode() + b"\n"
    return [line, line.replace(b"p01", b"p02"), line.replace(b'"k"', "\"caf\u00e9\"".encode())]

SEEDS = {
    "domain": [(BW / "domain.pddl").read_bytes(), (COOKING / "domain.pddl").read_bytes()],
    "yaml": [(BW / "domain.yaml").read_bytes(), (COOKING / "domain.yaml").read_bytes()],
}

SEEDS["problem"] = [_problem.pddl.encode()]

SEEDS["plan"] = ["".join(f"{a}\n" for a in _problem.plan).encode(), b"; comment\n(pickup b1)\n(stack b1 b2)\n"]

SEEDS["jsonl"] = [b"".join(_record_lines())]

TOKENS = [b"(", b")", b" ", b"\n", b"-", b"?x", b":action", b":parameters", b":precondition", b":effect",
          b"(and", b"(not", b"(define", b":requirements", b":strips", b":typing", b"block", b"b1", b"\xff",
          b"\xc3", b"\x00", b";", b"\"", b"{", b"}", b"[", b"]", b":", b"'", b"&", b"*", b"!!python/object",
          b"\xe2\x82", b"\\u0000", "é".encode(), b"9" * 30]

def _one_line(exc: InputError) -> None:
    text = str(exc)
    assert "\n" not in text and len(text) <= MAX_MESSAGE + 300, text[:500]

@st.composite
def mutated(draw, seeds: list[bytes]) -> bytes:
    data = bytearray(draw(st.sampled_from(seeds)))
    for _ in range(draw(st.integers(1, 6))):
        if not data:
            break
        i = draw(st.integers(0, len(data) - 1))
        op = draw(st.sampled_from(["flip", "cut", "insert", "delete", "repeat", "truncate"]))
        if op == "flip":
            data[i] = draw(st.integers(0, 255))
        elif op == "cut":
            del data[i : i + draw(st.integers(1, 64))]
        elif op == "insert":
            data[i:i] = draw(st.sampled_from(TOKENS))
        elif op == "delete":
            del data[i]
        elif op == "repeat":
            j = min(len(data), i + draw(st.integers(1, 40)))
            data[i:i] = data[i:j] * draw(st.integers(1, 4))
        else:
            del data[i:]
    return bytes(data)

def inputs(kind: str) -> st.SearchStrategy[bytes]:
    return st.one_of(
        mutated(SEEDS[kind]),
        st.binary(max_size=600),
        st.text(max_size=600).map(lambda s: s.encode("utf-8")),
        st.lists(st.sampled_from(TOKENS), max_size=80).map(b"".join),
    )

def _file(name: str, data: bytes) -> Path:
    d = Path(tempfile.mkdtemp(dir=SCRATCH))
    p = d / name
    p.write_bytes(data)
    return p

@pytest.fixture(autouse=True, scope="module")
def _cleanup():
    yield
    import shutil

    shutil.rmtree(SCRATCH, ignore_errors=True)
