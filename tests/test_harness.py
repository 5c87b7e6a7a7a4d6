"""The harness's own cost per LM call, kept honest.

`TypedJSONAdapter` (ip_runtime/lm/adapter.py) builds each signature's response format once, where DSPy's
`JSONAdapter` builds a pydantic model and its JSON schema on every call (CPU on the critical path of a
latency-bound job; benchmarks/bench_call_cpu.py measures it). The cache may change nothing a model sees: the
jobs below send, byte for byte, the request bodies they send with DSPy's own `_prepare_response_format`,
to a real HTTP endpoint through the real litellm path (`lm=vllm`).
"""

from __future__ import annotations

from pathlib import Path

import dspy
import pytest
from netutil import NO_LOOPBACK, loopback_ok

from ip_runtime.lm import TypedJSONAdapter
from support.configs import PAPER_METHODS, composed
from support.loopback import LoopbackLLM

pytestmark = pytest.mark.skipif(not loopback_ok(), reason=NO_LOOPBACK)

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
