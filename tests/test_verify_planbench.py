"""A PlanBench-style results file -> an ip-verify manifest (scripts/planbench_manifest.py), judged and compared
with the file's VAL verdicts; name maps on their own.

The results file here is made in PlanBench's shape (``instances`` with ``instance_id``, ``extracted_llm_plan``,
``llm_correct``; problems named ``instance-<id>.pddl``) from generated blocksworld problems: the benchmark's
own files are not shipped with the repository and the tests do not touch the network.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

import pytest

from ip_runtime.domains import load_domain
from ip_runtime.core.errors import InputError
from ip_runtime.planning.generators import generate
from ip_runtime.validation.manifest import NameMap, load_names

REPO = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
ENV = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True"}


def test_a_planbench_style_file_is_converted_judged_and_compared(tmp_path):
    d = load_domain("blocksworld")
    inst = tmp_path / "instances" / "generated_basic"
    inst.mkdir(parents=True)
    items = []
    for k, p in enumerate(generate(d, 4, 3, seed=11), start=1):
        (inst / f"instance-{k}.pddl").write_text(p.pddl)
        plans = {"ok": list(p.plan), "bad": list(p.plan)[1:], "none": None}
        kind = list(plans)[k - 1]
        plan = plans[kind]
        items.append({"instance_id": k, "query": f"task {k}", "extracted_llm_plan": None if plan is None else
                      "\n".join(plan) + "\n", "llm_correct": kind == "ok"})
    results = tmp_path / "task_1_plan_generation.json"
    results.write_text(json.dumps({"task": "task_1_plan_generation", "engine": "x", "instances": items}))
    manifest = tmp_path / "bw.jsonl"
    conv = [sys.executable, str(REPO / "scripts" / "planbench_manifest.py")]
    p = subprocess.run([*conv, str(results), "--instances", str(inst), "--domain", str(d.pddl_path),
                        "--out", str(manifest)], capture_output=True, text=True, env=ENV)
    assert p.returncode == 0, p.stderr
    rows = [json.loads(x) for x in manifest.read_text().splitlines()]
    assert [r["id"] for r in rows] == ["1", "2", "3"] and rows[0]["task_text"] == "task 1"
    run_dir = tmp_path / "v"
    v = subprocess.run([str(BIN / "ip-verify"), f"plans={manifest}", "method=external_validator",
                        f"hydra.run.dir={run_dir}", "progress=false"], capture_output=True, text=True, env=ENV,
                       timeout=300)
    assert v.returncode == 0, v.stderr
    c = subprocess.run([*conv, "--compare", str(run_dir / "verifications.jsonl"), f"{manifest}.val.jsonl"],
                       capture_output=True, text=True, env=ENV)
    assert c.returncode == 0 and "3 plans: accepted == VAL on 3 (100.0 %)" in c.stdout, c.stdout + c.stderr


def test_name_maps_rewrite_actions_objects_and_atoms(tmp_path):
    m = NameMap.from_mapping({"actions": {"Attack": "pick-up", "feast": "unstack"}, "objects": {"red": "a"},
                              "predicates": {"craves": "on", "province": "clear"}}, "names")
    assert m.plan_text("0: (ATTACK red) [1]\n(feast red blue) ; a comment") == \
        "0: (pick-up a) [1]\n(unstack a blue) ; a comment"
    assert m.atom("(craves red blue)") == "(on a blue)" and m.atom("(province red)") == "(clear a)"
    flat = NameMap.from_mapping({"red": "a", "attack": "pick-up"}, "names")
    assert flat.plan_text("(attack red)") == "(pick-up a)"
    assert not NameMap() and NameMap().plan_text("(x y)") == "(x y)"
    (tmp_path / "n.yaml").write_text("actions: {attack: pick-up}\nobjects: {red: a}\n")
    assert load_names(tmp_path / "n.yaml").merged(NameMap.from_mapping({"objects": {"red": "b"}}, "x")).plan_text(
        "(attack red)") == "(pick-up b)"
    for bad, msg in [({"colours": {}}, "unknown section 'colours'"), ({"objects": ["a"]}, "names.objects"),
                     ({"objects": {"a b": "c"}}, "single words"), ([1], "expected a mapping")]:
        with pytest.raises(InputError, match=msg):
            NameMap.from_mapping(bad, "names")
    (tmp_path / "bad.yaml").write_text("actions: [\n")
    with pytest.raises(InputError, match="bad.yaml: not a YAML name map"):
        load_names(tmp_path / "bad.yaml")
