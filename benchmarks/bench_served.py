"""Parse rate of typed answers: the embedded model vs the same GGUF behind a real server.

Starts llama-cpp-python's server (``python -m llama_cpp.server``) on 127.0.0.1 with the shipped SmolLM2
GGUF, runs the same InversePrompt episodes through ``lm=embedded`` and through the server (``lm=vllm`` and
``lm=openai`` with a dummy key and ``lm.api_base``), and prints, per run, how many of the model's answers
parse into their step's type. Each answer in ``transcripts.jsonl`` is parsed again here with the JSON
adapter against the step's per-task signature, so the figure does not depend on the code under test and a
run of another checkout (``--repo``, e.g. an export of main) is measured the same way.

    python benchmarks/bench_served.py                                  # this checkout, json_object_schema
    python benchmarks/bench_served.py --repo /tmp/main --structured ""  # main as it was (no lm.structured)
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from support.loopback import LlamaCppServer  # noqa: E402


def parse_rate(run_dir: Path, domain_name: str, n: int) -> tuple[int, int, int]:
    """(answers that parse, answers, requests without an answer) of one run's transcripts."""
    from ip_runtime.domains import load_domain
    from ip_runtime.lm import TypedJSONAdapter, read_transcript
    from signatures import SIGNATURES, constrained, vocabulary

    vocab = vocabulary(load_domain(domain_name), n)
    adapter = TypedJSONAdapter()
    ok = answered = failed = 0
    for line in read_transcript(run_dir / "transcripts.jsonl"):
        if line.get("response") is None:
            failed += 1
            continue
        answered += 1
        step = (line.get("tags") or {}).get("step")
        try:
            adapter.parse(constrained(SIGNATURES[step], vocab), line["response"])
            ok += 1
        except Exception:
            pass
    return ok, answered, failed


def run(repo: Path, name: str, overrides: list[str], out: Path, env: dict[str, str]) -> dict:
    run_dir = out / name
    cmd = [sys.executable, "-m", "ip_runtime.cli.run", *overrides, f"hydra.run.dir={run_dir}"]
    start = time.perf_counter()
    proc = subprocess.run(cmd, cwd=out, env={**env, "PYTHONPATH": str(repo)}, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        print(f"{name}: ip-run exited {proc.returncode}: {proc.stderr[-1500:]}", file=sys.stderr)
    records = [json.loads(x) for x in (run_dir / "episodes.jsonl").read_text().splitlines() if x.strip()] \
        if (run_dir / "episodes.jsonl").is_file() else []
    return {"run_dir": run_dir, "records": records, "wall_s": wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repo", type=Path, default=REPO, help="the checkout whose ip-run is measured")
    ap.add_argument("--lm", nargs="+", default=["embedded", "vllm", "openai"])
    ap.add_argument("--structured", default="json_object_schema",
                    help='lm.structured for the served runs ("" to leave it out, e.g. for main as it was)')
    ap.add_argument("--count", type=int, default=1)
    ap.add_argument("--max-refinements", type=int, default=1)
    ap.add_argument("--max-steps", type=int, default=1)
    ap.add_argument("--method", default="inverse_prompt")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()

    out = args.out or Path(tempfile.mkdtemp(prefix="bench-served-"))
    out.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True", "OPENAI_API_KEY": "sk-dummy-not-a-key",
           "DSPY_CACHEDIR": str(out / "dspy-cache")}
    common = [f"method={args.method}", f"count={args.count}", f"max_refinements={args.max_refinements}",
              f"max_steps={args.max_steps}", "cache=false", "progress=false"]
    structured = [f"lm.structured={args.structured}"] if args.structured else []
    served = [lm for lm in args.lm if lm != "embedded"]
    results = {}
    server = LlamaCppServer(n_threads=args.threads).start() if served else None
    try:
        for lm in args.lm:
            if lm == "embedded":
                extra = ["lm=embedded", f"lm.n_threads={args.threads}"]
            elif lm == "vllm":
                extra = ["lm=vllm", f"lm.api_base={server.api_base}", f"lm.model=hosted_vllm/{server.alias}",
                         "lm.timeout_s=1800", *structured]
            else:  # a local CPU server: openai's 60 s timeout is for the hosted API
                extra = [f"lm={lm}", f"lm.api_base={server.api_base}", "lm.timeout_s=1800", *structured]
            results[lm] = run(args.repo, lm, [*common, *extra], out, env)
    finally:
        if server is not None:
            server.stop()
    print(f"repo {args.repo}  method={args.method} count={args.count} max_refinements={args.max_refinements} "
          f"max_steps={args.max_steps}  (runs in {out})")
    print(f"{'lm':<10} {'parsed':>12} {'no answer':>10} {'lm_calls':>9} {'requests':>9} {'errors':>7} {'wall s':>7}")
    for lm, res in results.items():
        ok, answered, failed = parse_rate(res["run_dir"], "blocksworld", 3)
        recs = res["records"]
        calls = sum(r.get("lm_calls", 0) for r in recs)
        requests = sum(r.get("lm_requests", 0) for r in recs) if recs and "lm_requests" in recs[0] else "-"
        errors = sum(1 for r in recs if r.get("error"))
        rate = f"{ok}/{answered}" + (f" {100 * ok / answered:.0f}%" if answered else "")
        print(f"{lm:<10} {rate:>12} {failed:>10} {calls:>9} {requests!s:>9} {errors:>7} {res['wall_s']:>7.1f}")
        for r in recs:
            print(f"    {r['problem_id']}: attempts={r['attempts']} translation_ok={r.get('translation_ok')} "
                  f"success={r['success']} error={(r.get('error') or '')[:120]!r}")


if __name__ == "__main__":
    main()
