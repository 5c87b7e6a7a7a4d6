"""`ip_runtime.validation.manifest`: name maps of plan manifests (`NameMap`, `load_names`): a benchmark's action, object
and predicate names rewritten into the domain's (flat or per kind, a line's map over the file's), read alike by
ip-verify and ip-validate --batch with the verdicts of the plain names, and bad maps refused by name."""

from __future__ import annotations

import json
import os

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
import pytest
from support.verify import composed, records

from ip_runtime.cli.validate import batch
from ip_runtime.core.errors import InputError
from ip_runtime.domains import load_domain
from ip_runtime.planning.generators import generate
from ip_runtime.records.episode import read_jsonl
from ip_runtime.validation.manifest import NameMap, load_names
from ip_runtime.verify import run


# ------------------------------------------------------------------------------- name maps
def test_a_benchmark_s_names_are_mapped_to_the_domain_s(tmp_path):
    d = load_domain("blocksworld")
    problems = generate(d, 3, 2, seed=3)
    colours = {"b1": "red", "b2": "blue", "b3": "orange"}
    actions = {"pickup": "attack", "putdown": "succumb", "stack": "overcome", "unstack": "feast"}
    rows, plain = [], []
    for p in problems:
        (tmp_path / f"{p.problem_id}.pddl").write_text(p.pddl)
        for k, plan in enumerate([list(p.plan), list(p.plan)[::-1], list(p.plan)[:-1]]):
            text = "\n".join(plan)
            obf = text
            for a, b in actions.items():
                obf = obf.replace(f"({a} ", f"({b.upper()} ")
            for a, b in colours.items():
                obf = obf.replace(f" {a}", f" {b}")
            base = {"domain": "blocksworld", "problem": f"{p.problem_id}.pddl"}
            plain.append({**base, "id": f"{p.problem_id}-{k}", "plan_text": text})
            rows.append({**base, "id": f"{p.problem_id}-{k}", "plan_text": obf,
                         **({"names": {"objects": {"orange": "b3"}}} if k == 0 else {})})
    names = tmp_path / "names.yaml"
    names.write_text("actions: {" + ", ".join(f"{b}: {a}" for a, b in actions.items()) + "}\n"
                     "objects: {red: b1, blue: b2, orange: b9}\n")  # the line's own map wins for orange
    (tmp_path / "obf.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (tmp_path / "plain.jsonl").write_text("".join(json.dumps(r) + "\n" for r in plain))
    with pytest.raises(InputError, match=r"obf.jsonl:2: plan_text.*unknown object 'b9'"):
        run(composed([f"plans={tmp_path / 'obf.jsonl'}", "method=external_validator", f"run_dir={tmp_path / 'x'}",
                      f"verify.names={names}", "progress=false", "verify.unreadable=error"]))
    rows = [{**r, "names": {"objects": {"orange": "b3"}}} for r in rows]
    (tmp_path / "obf.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    run(composed([f"plans={tmp_path / 'obf.jsonl'}", "method=external_validator", f"run_dir={tmp_path / 'o'}",
                  f"verify.names={names}", "progress=false"]))
    run(composed([f"plans={tmp_path / 'plain.jsonl'}", "method=external_validator", f"run_dir={tmp_path / 'p'}",
                  "progress=false"]))
    obf, pl = records(tmp_path / "o"), records(tmp_path / "p")
    assert {k: (r.plan, r.valid, r.accepted, r.first_invalid_step) for k, r in obf.items()} == \
        {k: (r.plan, r.valid, r.accepted, r.first_invalid_step) for k, r in pl.items()}
    assert all(r.names for r in obf.values()) and not any(r.names for r in pl.values())
    assert {r.valid for r in pl.values()} == {True, False}
    # ip-validate --batch reads the same format, a line's names included
    full = {"actions": {b: a for a, b in actions.items()}, "objects": {b: a for a, b in colours.items()}}
    (tmp_path / "own.jsonl").write_text("".join(json.dumps({**r, "names": full}) + "\n" for r in rows))
    out = tmp_path / "b.jsonl"
    with out.open("w") as fh:
        batch(str(tmp_path / "own.jsonl"), out=fh, err=open(os.devnull, "w"))
    got = {r["id"]: r for r in read_jsonl(out)}
    assert {k: (g["error"], g["valid"]) for k, g in got.items()} == {k: (None, r.valid) for k, r in pl.items()}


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
