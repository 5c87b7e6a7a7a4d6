"""Hand-made records with a known success-against-cost frontier, for the report's, the viewer's and the browser's
frontier tests: `PLAN` (per domain and method: episodes, solved, tokens and calls per episode), `records` made from it
plus an episode that did not run, the `run_dir` fixture holding them, and `ON_TOKENS` and `ON_CALLS`, the (domain,
method) points on the frontier by tokens and by calls."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
from ip_runtime.records.episode import INFRASTRUCTURE, EpisodeRecord  # noqa: E402

MODEL = "local/smollm2"

# domain -> method -> (episodes, solved, tokens per episode, calls per episode)
PLAN = {
    "blocksworld": {
        "no_validator": (10, 3, 1000, 5),
        "llm_modulo": (10, 3, 1000, 5),  # the same point as no_validator: neither dominates the other
        "self_consistency": (10, 3, 1500, 8),  # dearer than no_validator on both axes, no more successful
        "self_correction": (10, 5, 5000, 10),  # dearer in tokens than inverse_prompt and less successful
        "inverse_prompt": (10, 6, 4000, 20),
        "tree_search": (10, 9, 20000, 60),
    },
    "gripper": {
        "inverse_prompt": (4, 2, 100, 3),
        "no_validator": (4, 1, 200, 3),
    },
}

def records() -> list[EpisodeRecord]:
    out = []
    for domain, methods in PLAN.items():
        for method, (episodes, solved, tokens, calls) in methods.items():
            for k in range(episodes):
                out.append(EpisodeRecord(domain=domain, n=3, problem_id=f"p{k:02d}", seed=0, method=method, model=MODEL,
                                         success=k < solved, validator_accepted=None, attempts=1, plan=[],
                                         lm_calls=calls, prompt_tokens=tokens - 100, completion_tokens=100,
                                         reasoning_tokens=40 if method == "tree_search" else 0))
    # an episode that did not run: in no rate and no mean (its cost is the cost table's)
    out.append(EpisodeRecord(domain="blocksworld", n=3, problem_id="p99", seed=0, method="inverse_prompt", model=MODEL,
                             success=False, validator_accepted=None, attempts=0, plan=[], lm_calls=1,
                             prompt_tokens=999_999, error=INFRASTRUCTURE + "LMTimeoutError: timed out"))
    return out

@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("frontier")
    (d / "episodes.jsonl").write_text("".join(r.model_dump_json() + "\n" for r in records()), encoding="utf-8")
    return d

ON_TOKENS = {("blocksworld", m) for m in ("no_validator", "llm_modulo", "inverse_prompt", "tree_search")} | {
    ("gripper", "inverse_prompt")}

ON_CALLS = {("blocksworld", m) for m in ("no_validator", "llm_modulo", "self_correction", "inverse_prompt",
                                         "tree_search")} | {("gripper", "inverse_prompt")}
