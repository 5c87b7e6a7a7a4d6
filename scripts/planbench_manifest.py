"""Turn a PlanBench-style results file into an ip-verify manifest (and VAL's verdicts beside it).

    python scripts/planbench_manifest.py RESULTS.json --instances DIR --domain DOMAIN.pddl \\
        [--names NAMES.yaml] [--pattern instance-{id}.pddl] --out plans.jsonl

RESULTS.json is PlanBench's shape (``{"instances": [{"instance_id": 7, "extracted_llm_plan": "(unstack b a)\\n...",
"llm_correct": true, ...}, ...]}``; a bare list of such objects works too); each instance's problem file is
``DIR/<pattern>``. Writes one manifest line per instance (``id``, ``domain``, ``problem``, ``plan_text``,
``task_text`` when the instance has a ``query``, ``names`` when ``--names`` is given) and ``<out>.val.jsonl``
with ``{"id", "val"}`` (the benchmark's recorded VAL verdict, ``llm_correct``) to compare with:

    ip-verify plans=plans.jsonl method=external_validator hydra.run.dir=out/v
    python scripts/planbench_manifest.py --compare out/v/verifications.jsonl plans.jsonl.val.jsonl

An instance without a plan (the model's answer could not be read: ``extracted_llm_plan`` null) gets the
empty plan, which VAL also judges invalid unless the goal already holds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def convert(results: Path, instances: Path, domain: Path, out: Path, pattern: str, names: Path | None) -> int:
    data = json.loads(results.read_text(encoding="utf-8"))
    items = data.get("instances", data) if isinstance(data, dict) else data
    if not isinstance(items, list):
        raise SystemExit(f"{results}: expected {{'instances': [...]}} or a list of instances")
    name_map = None
    if names is not None:
        import yaml

        name_map = yaml.safe_load(names.read_text(encoding="utf-8"))
    rows, val = [], []
    for k, inst in enumerate(items):
        if not isinstance(inst, dict) or "instance_id" not in inst:
            raise SystemExit(f"{results}: instance {k}: no instance_id")
        ident = str(inst["instance_id"])
        problem = instances / pattern.format(id=ident)
        if not problem.is_file():
            raise SystemExit(f"{problem}: instance {ident}'s problem file not found (see --pattern)")
        row = {"id": ident, "domain": str(domain.resolve()) if domain.exists() else str(domain),
               "problem": str(problem.resolve()),
               "plan_text": inst.get("extracted_llm_plan") or ""}
        if isinstance(inst.get("query"), str):
            row["task_text"] = inst["query"]
        if name_map:
            row["names"] = name_map
        rows.append(row)
        correct = inst.get("llm_correct", inst.get("correct"))
        val.append({"id": ident, "val": None if correct is None else bool(correct)})
    out.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")
    Path(f"{out}.val.jsonl").write_text("".join(json.dumps(v) + "\n" for v in val), encoding="utf-8")
    print(f"{len(rows)} plans -> {out} (VAL's verdicts: {out}.val.jsonl)", file=sys.stderr)
    return 0


def compare(verifications: Path, val_file: Path) -> int:
    """How often ip-verify's `accepted` (and the simulator's `valid`) equal the benchmark's VAL verdict."""
    val = {v["id"]: v["val"] for v in map(json.loads, val_file.read_text().splitlines()) if v["val"] is not None}
    recs = {r["id"]: r for r in map(json.loads, verifications.read_text().splitlines())}
    both = sorted(set(val) & set(recs))
    acc = sum(recs[i]["accepted"] == val[i] for i in both)
    sim = sum(recs[i]["valid"] == val[i] for i in both)
    print(f"{len(both)} plans: accepted == VAL on {acc} ({100 * acc / max(1, len(both)):.1f} %), "
          f"the simulator's valid == VAL on {sim} ({100 * sim / max(1, len(both)):.1f} %)")
    for i in [i for i in both if recs[i]["valid"] != val[i]][:10]:
        print(f"  differs: {i}: VAL {val[i]}, simulator {recs[i]['valid']}")
    return 0 if sim == len(both) else 1


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", type=Path, nargs="?")
    ap.add_argument("--instances", type=Path, help="the folder of the instances' problem files")
    ap.add_argument("--domain", type=Path, help="the benchmark's domain.pddl (or a domain name or folder)")
    ap.add_argument("--pattern", default="instance-{id}.pddl", help="problem file name (default %(default)s)")
    ap.add_argument("--names", type=Path, help="a YAML name map added to every line (docs/verify.md)")
    ap.add_argument("--out", type=Path, default=Path("plans.jsonl"))
    ap.add_argument("--compare", nargs=2, type=Path, metavar=("VERIFICATIONS", "VAL"),
                    help="compare ip-verify's records with the VAL verdicts written by a conversion")
    args = ap.parse_args(argv)
    if args.compare:
        return compare(*args.compare)
    if not (args.results and args.instances and args.domain):
        ap.error("give RESULTS.json, --instances and --domain (or --compare)")
    return convert(args.results, args.instances, args.domain, args.out, args.pattern, args.names)


if __name__ == "__main__":
    sys.exit(main())
