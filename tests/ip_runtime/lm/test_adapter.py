"""`ip_runtime.lm.adapter`: `TypedJSONAdapter` against a loopback endpoint. With ``repair=1`` an unreadable answer is
re-asked once, quoting the parse error and constrained like the first request (the re-ask tagged in the transcript);
without repair it fails the step. Its cached response formats send the very bytes DSPy's own builder sends, for every
paper method, the translation step, ip-verify's judgements and two other schema placements, building a format only on a
cache miss."""

from __future__ import annotations

import os
from pathlib import Path

import dspy
import pytest
from dspy.utils.exceptions import AdapterParseError
from support.configs import PAPER_METHODS, composed
from support.loopback import LoopbackLLM
from support.netutil import NO_LOOPBACK, loopback_ok

from ip_runtime.lm import TypedJSONAdapter

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from support.lm_wire import _probe

from ip_runtime.lm import (  # noqa: E402
    TranscriptWriter,
    build_lm,
    read_transcript,
)

pytestmark = [
    pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK),
]

DSPY_FORMAT = dspy.JSONAdapter._prepare_response_format

# (config, overrides): every paper method's steps, the translation step, ip-verify's judgements, and the
# schema placed as two other providers take it
JOBS = [("config", [f"method={m}", "translate=false"]) for m in PAPER_METHODS] + [
    ("config", ["method=inverse_prompt", "translate=true"]),
    ("verify", ["method=self_correction"]),
    ("config", ["method=self_correction", "translate=false", "lm.structured=json_object_schema"]),
    ("config", ["method=self_correction", "translate=false", "lm.structured=guided_json"]),
]

def _bodies(tmp_path: Path, tag: str, name: str, extra: list[str], plans: Path | None) -> list[bytes]:
    from ip_runtime.run.job import run as run_episodes
    from ip_runtime.verify import run as run_verify

    with LoopbackLLM(delay_s=0.0, plan_length=3, max_requests=5_000, lifetime_s=600) as srv:
        args = ["lm=vllm", f"lm.api_base={srv.api_base}", "lm.model=hosted_vllm/loopback", "lm.num_retries=0",
                "cache=false", "progress=false", "workers=1", f"run_dir={tmp_path / tag}", *extra]
        if name == "verify":
            run_verify(composed([f"plans={plans}", *args], "verify"))
        else:
            run_episodes(composed(["count=2", *args]))
        return list(srv.raw_seen)

def _plans(tmp_path: Path) -> Path:
    import json

    from ip_runtime.domains import load_domain
    from ip_runtime.planning.generators import generate

    d = load_domain("blocksworld")
    rows = []
    for p in generate(d, 3, 2, seed=5):
        prob = tmp_path / f"{p.problem_id}.pddl"
        prob.write_text(p.pddl)
        rows.append({"id": p.problem_id, "domain": str(d.pddl_path), "problem": prob.name,
                     "plan_text": "".join(f"{a}\n" for a in p.plan)})
    out = tmp_path / "plans.jsonl"
    out.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return out

@pytest.mark.slow
def test_the_response_format_cache_sends_the_bytes_dspy_sends(tmp_path: Path, monkeypatch) -> None:
    plans = _plans(tmp_path)
    builds = {"n": 0}

    def counted(self, lm, lm_kwargs, signature):
        builds["n"] += 1
        return DSPY_FORMAT(self, lm, lm_kwargs, signature)

    for k, (name, extra) in enumerate(JOBS):
        with monkeypatch.context() as m:  # DSPy's own: a format built on every call
            m.setattr(TypedJSONAdapter, "_prepare_response_format", DSPY_FORMAT)
            plain = _bodies(tmp_path, f"plain-{k}", name, extra, plans)
        with monkeypatch.context() as m:  # the cache: DSPy's builder runs only on a miss
            m.setattr(dspy.JSONAdapter, "_prepare_response_format", counted)
            builds["n"] = 0
            cached = _bodies(tmp_path, f"cached-{k}", name, extra, plans)
        assert len(plain) >= 4, (name, extra, len(plain))
        assert any(b'"properties"' in b for b in plain), (name, extra)  # a schema was sent
        assert cached == plain, (name, extra, next(i for i, (a, b) in enumerate(zip(cached, plain)) if a != b)
                                 if len(cached) == len(plain) else (len(cached), len(plain)))
        assert builds["n"] < len(cached) / 2, (name, extra, builds["n"], len(cached))


@pytest.fixture(autouse=True)
def keys(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-test-dummy-0000")
    monkeypatch.setenv("GEMINI_API_KEY", "gm-test-dummy-0000")
    for name in ("OPENAI_API_BASE", "OPENAI_BASE_URL", "GEMINI_API_BASE"):
        monkeypatch.delenv(name, raising=False)

def test_repair_re_asks_once_quoting_the_parse_error(tmp_path):
    with LoopbackLLM(delay_s=0.0, faults=["garbage"], lifetime_s=600) as srv:
        path = tmp_path / "t.jsonl"
        lm = build_lm("vllm", transcript=TranscriptWriter(path), api_base=srv.api_base, cache=False, repair=1)
        usage, error = _probe(lm)
        assert error is None and srv.requests == 2
        (_, again) = srv.requests_seen[1]
    assert (usage["lm_calls"], usage["lm_repairs"], usage["lm_requests"]) == (2, 1, 2)
    assert again["messages"][-2] == {"role": "assistant", "content": "no JSON here, sorry"}
    assert "could not be read" in again["messages"][-1]["content"] and "JSON" in again["messages"][-1]["content"]
    assert "response_format" in again  # the re-ask is constrained like the first
    first, second = read_transcript(path)
    assert "repair" not in first["tags"] and second["tags"]["repair"] == 1

def test_without_repair_an_unreadable_answer_fails_the_step(tmp_path):
    with LoopbackLLM(delay_s=0.0, faults=["garbage"], lifetime_s=600) as srv:
        lm = build_lm("vllm", api_base=srv.api_base, cache=False)
        usage, error = _probe(lm)
        assert srv.requests == 1
    assert isinstance(error, AdapterParseError) and usage["lm_calls"] == 1 and usage["lm_repairs"] == 0
