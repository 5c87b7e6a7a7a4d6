"""A campaign on a flaky endpoint, healed by a rerun against a healthy one at another port.

Runs the real ``ip-run`` (a subprocess, so any checkout can be measured: ``--repo``) in three phases and
prints what each left in its run directory, read from the files with plain JSON (not with the code under
test):

1. ``flaky``: ``count`` blocksworld problems with ``workers`` against `support.loopback.FlakyLLM` at the
   fault rates `support.loopback.CAMPAIGN_RATES` (25 % HTTP 429 with ``Retry-After: 1``, 10 % HTTP 500,
   8 % stalls past ``lm.timeout_s=2``, 5 % connection resets, 5 % truncated bodies; seeded);
2. ``healed``: the same command into the same directory against a healthy server at another port;
3. ``down``: the same command into a new directory against an address where every connection is refused.

For each: the exit code, the wall time, the records and distinct keys in episodes.jsonl, how many keys'
latest record is an infrastructure error (and of which types), the requests the records count against
those the servers saw, and the last line of stderr.

    python benchmarks/bench_campaign.py                      # this checkout
    python benchmarks/bench_campaign.py --flaky-breaker 0    # the flaky phase runs every episode
    git archive main | tar -x -C /tmp/main && python benchmarks/bench_campaign.py --repo /tmp/main
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from support.loopback import CAMPAIGN_RATES, FlakyLLM, refused_api_base  # noqa: E402

INFRA = "infrastructure error: "
IP_RUN = "import sys; from ip_runtime.cli.run import main; main()"


def records(run_dir: Path) -> list[dict]:
    path = run_dir / "episodes.jsonl"
    if not path.exists():
        return []
    out = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass
    return out


def ip_run(repo: Path, overrides: list[str]) -> tuple[int, float, str]:
    env = {**os.environ, "LITELLM_LOCAL_MODEL_COST_MAP": "True", "PYTHONPATH": str(repo), "VLLM_API_KEY": ""}
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", IP_RUN, *overrides], cwd=repo, env=env, capture_output=True, text=True,
                       timeout=1800)
    lines = [line for line in p.stderr.splitlines() if line.strip()]
    return p.returncode, time.perf_counter() - t0, lines[-1] if lines else ""


def figures(phase: str, code: int, wall: float, last: str, run_dir: Path, seen: int | None) -> None:
    recs = records(run_dir)
    latest: dict[str, dict] = {}
    for r in recs:
        latest[r["key"]] = r
    broken = [r for r in latest.values() if str(r.get("error") or "").startswith(INFRA)]
    kinds = Counter(str(r["error"])[len(INFRA):].split(":", 1)[0] for r in broken)
    counted = sum(int(r.get("lm_requests") or 0) for r in recs)
    ran = [r for r in latest.values() if r not in broken]
    requests = (f"requests counted {counted}, seen {seen}" if seen is not None
                else f"requests counted {counted} (refused: no server saw them)")
    print(f"{phase:>7}: exit {code}, {wall:6.1f} s, {len(recs)} records, {len(latest)} keys, "
          f"{len(broken)} keys not run (infrastructure errors{': ' + repr(dict(kinds)) if kinds else ''}), "
          f"{sum(bool(r.get('success')) for r in ran)}/{len(ran)} ran solved; {requests}")
    print(f"{'':>9}stderr: {last[:300]}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repo", type=Path, default=REPO, help="the checkout to run (default: this one)")
    ap.add_argument("--count", type=int, default=16)
    ap.add_argument("--workers", type=int, default=8)
    ap.add_argument("--seed", type=int, default=2, help="the fault generator's seed")
    ap.add_argument("--method", default="inverse_prompt")
    ap.add_argument("--flaky-breaker", type=int, default=None, metavar="N",
                    help="lm.breaker for the flaky and healed phases (default: the config's, 5; 0 lets the flaky phase "
                         "run every episode, no breaker stopping it; a checkout without the key ignores it)")
    ap.add_argument("--timeout", type=float, default=2.0, help="lm.timeout_s")
    args = ap.parse_args()

    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmp:
        run_dir = Path(tmp) / "run"
        base = ["lm=vllm", "lm.model=hosted_vllm/loopback", f"lm.timeout_s={args.timeout}", f"method={args.method}",
                "translate=false", f"count={args.count}", f"workers={args.workers}", "cache=false", "progress=false"]
        print(f"repo {args.repo}; {args.count} blocksworld problems, workers={args.workers}, lm.timeout_s={args.timeout}; "
              f"faults {CAMPAIGN_RATES} (seed {args.seed}); load {os.getloadavg()[0]:.1f}")
        has_breaker = "breaker:" in (args.repo / "conf" / "lm" / "vllm.yaml").read_text(encoding="utf-8")
        if args.flaky_breaker is not None and has_breaker:
            base.append(f"lm.breaker={args.flaky_breaker}")
        with FlakyLLM(CAMPAIGN_RATES, seed=args.seed, stall_s=4 * args.timeout) as flaky:
            code, wall, last = ip_run(args.repo, [*base, f"lm.api_base={flaky.api_base}", f"hydra.run.dir={run_dir}"])
            seen_flaky = flaky.requests
            faults = dict(flaky.by_fault)
        print(f"  flaky server saw {seen_flaky} requests: {faults}")
        figures("flaky", code, wall, last, run_dir, seen_flaky)
        with FlakyLLM({}) as healthy:
            code, wall, last = ip_run(args.repo, [*base, f"lm.api_base={healthy.api_base}", f"hydra.run.dir={run_dir}"])
            seen_healthy = healthy.requests
        print(f"  healthy server (another port) saw {seen_healthy} requests")
        figures("healed", code, wall, last, run_dir, seen_flaky + seen_healthy)
        down_dir = Path(tmp) / "down"
        down = [a for a in base if not a.startswith("lm.breaker=")]  # the default breaker
        code, wall, last = ip_run(args.repo, [*down, f"lm.api_base={refused_api_base()}", f"hydra.run.dir={down_dir}"])
        figures("down", code, wall, last, down_dir, None)


if __name__ == "__main__":
    main()
