"""Prompts are the same in every process: the prompt material (domain descriptions, vocabularies, answer schemas) does
not depend on PYTHONHASHSEED, and a run recorded in-process replays exactly through ip-run lm=replay in another
process."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
from support.configs import composed  # noqa: E402
from support.scripted import oracle_factory  # noqa: E402

from ip_runtime.records.episode import read_jsonl  # noqa: E402
from ip_runtime.run.job import run  # noqa: E402

BIN = Path(sys.executable).parent

PROBE = """
import hashlib, json
import pydantic
from ip_runtime.domains import available_domains, load_domain
from pipelines.program import describe_domain, describe_vocabulary
from signatures import vocabulary
out = []
for name in available_domains():
    d = load_domain(name)
    v = vocabulary(d, 3)
    out += [describe_vocabulary(d, v), describe_domain(d), v._atom_regex(), repr(v.actions), repr(v.inverse_actions),
            "\\n".join(d.inverse_descriptions()), repr(list(d.model.predicates)), repr(list(d.model.constants))]
    for t in (v.next_action_type, v.inverse_action_type, v.state_type, v.goal_list_type, v.difference_type):
        out.append(json.dumps(pydantic.TypeAdapter(t).json_schema(), sort_keys=True))
print(hashlib.sha256("\\n".join(out).encode()).hexdigest())
"""

def _probe(seed: str) -> str:
    env = {**os.environ, "PYTHONHASHSEED": seed}
    return subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, check=True).stdout

@pytest.mark.subprocess
def test_prompt_material_does_not_depend_on_the_hash_seed():
    assert _probe("0") == _probe("1") == _probe("12345")

@pytest.mark.subprocess
def test_a_recorded_run_replays_exactly_in_another_process(tmp_path):
    rec_dir, rep_dir = tmp_path / "rec", tmp_path / "rep"
    run(composed(["count=2", f"run_dir={rec_dir}", "method=inverse_prompt", "cache=false"]),
        lm_factory=oracle_factory("blocksworld", count=2))
    env = {**os.environ, "PYTHONHASHSEED": "4242", "LITELLM_LOCAL_MODEL_COST_MAP": "True"}
    proc = subprocess.run([str(BIN / "ip-run"), "lm=replay", f"lm.path={rec_dir}", "count=2", "method=inverse_prompt",
                           "cache=false", "progress=false", f"hydra.run.dir={rep_dir}"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    fields = ("problem_id", "success", "validator_accepted", "attempts", "plan", "steps", "translation", "lm_calls")
    recorded = [{k: r[k] for k in fields} for r in read_jsonl(rec_dir / "episodes.jsonl")]
    replayed = [{k: r[k] for k in fields} for r in read_jsonl(rep_dir / "episodes.jsonl")]
    assert recorded and sorted(replayed, key=json.dumps) == sorted(recorded, key=json.dumps)
    assert all(r["error"] is None for r in read_jsonl(rep_dir / "episodes.jsonl"))
