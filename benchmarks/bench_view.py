"""Load time of the run viewer on a sweep of the paper's size, in a real headless Chromium (prints figures).

    .venv/bin/python benchmarks/bench_view.py [--sweep DIR] [--count 20] [--repeats 5] [--out DIR]

1. Makes (or reuses, when DIR already holds it) a synthetic sweep of the paper's size with the scripted
   engine of the tests (tests/support/scripted.py, simulator-backed): 3 domains x N in {3, 4} x `count` problems x 4
   methods = 480 episodes at count=20, every one a real `ip_runtime.run.job.run`, so records and transcripts
   are what `ip-run` writes. The paper's ~50k LM calls come from a weak model's mistakes
   (`support.synthetic_runs.PAPER_RATES`, `PAPER_PASSES`): 90 % of the episodes plan a wrong step (a wrong claimed
   state, or an action that is not applicable) at a random step of the first 1, 3, 6 or all 11 planning
   passes (5/15/20/60 %), so the methods that validate re-plan most of a plan each time. Measured: 51,867
   calls, 108 per episode over all four methods: No validator 13 (translation and plan steps), External
   validator 36, Self-correction 69, InversePrompt 315 (173 on Blocksworld, 271 on Ballmoving, 500 on
   Cooking, whose plans are ~20 steps; 7-9 attempts on average, at most 981 calls). (InversePrompt on the
   embedded model makes ~56 calls per episode on the default job, Blocksworld n=3.) Generating it took
   20 min (1,193 s at load 4-6) on 2 shared cores: make it once into a folder outside git and reuse it
   (`--sweep DIR`; an unfinished one resumes job by job).
2. Writes the page (`ip_runtime.view.build_view`) and reports its build time and sizes.
3. Opens it in Debian's chromium (`--headless --dump-dom`), `--repeats` times per view, and reads the
   page's own clock from the DOM: milliseconds from navigation start until the view is rendered
   (`data-since-start-ms`: parsing the page and its inline index, loading the episode's data file by a
   <script> tag where the view needs one, building the DOM), for the Overview, the Episodes table (all rows,
   and a filter), the episode with the most calls, the list of its calls, and one of its calls opened (which
   loads that call's file of 100 requests and answers). The browser's start-up is not part of it (reported
   apart, as the process's wall time).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")
REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests")]


def chromium() -> str:
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if not exe:
        sys.exit("bench_view: no chromium on PATH (scripts/setup.sh installs Debian's package as root)")
    return exe


def sweep_complete(root: Path) -> bool:
    """Every job of the sweep finished (each job writes summary.json last)."""
    return len(list(root.glob("*/summary.json"))) == 24


def collect_index(page: Path) -> list[dict]:
    """The page's episode index, as the page carries it."""
    text = page.read_text(encoding="utf-8")
    return json.loads(text.split("window.IPV_DATA=", 1)[1].split(";</script>", 1)[0])["episodes"]


def timed_dump(exe: str, page: Path, hash_: str, profile: Path) -> tuple[float, float, str]:
    url = page.resolve().as_uri() + (f"#{hash_}" if hash_ else "")
    start = time.perf_counter()
    proc = subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
                           f"--user-data-dir={profile}", "--dump-dom", url], capture_output=True, text=True, timeout=300)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        sys.exit(f"bench_view: chromium failed: {proc.stderr[-500:]}")
    body = re.search(r"<body([^>]*)>", proc.stdout)
    attrs = dict(re.findall(r'([\w-]+)="([^"]*)"', body.group(1) if body else ""))
    if attrs.get("data-ready") != "1":
        sys.exit(f"bench_view: the page did not finish rendering {hash_!r}")
    return float(attrs["data-since-start-ms"]), wall, proc.stdout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", type=Path, help="the synthetic sweep's folder (made if missing; default: a temp dir)")
    parser.add_argument("--count", type=int, default=20, help="problems per cell (20: the paper's 480 episodes)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, help="where to write the page (default: a temp dir, removed at the end)")
    args = parser.parse_args()
    exe = chromium()

    import logging

    logging.disable(logging.WARNING)
    from ip_runtime.records.episode import read_jsonl
    from ip_runtime.view import FILES_DIR, build_view
    from support.synthetic_runs import PAPER_PASSES, PAPER_RATES, make_sweep

    tmp = Path(tempfile.mkdtemp(prefix="bench-view-"))
    root = args.sweep or tmp / "sweep"
    if not sweep_complete(root):
        start = time.perf_counter()
        make_sweep(root, count=args.count, rates=PAPER_RATES, passes=PAPER_PASSES)
        print(f"synthetic sweep: made in {time.perf_counter() - start:.0f} s -> {root}")
    episodes = [r for f in sorted(root.rglob("episodes.jsonl")) for r in read_jsonl(f)]
    calls = sum(1 for f in sorted(root.rglob("transcripts.jsonl")) for _ in read_jsonl(f))
    t_bytes = sum(f.stat().st_size for f in root.rglob("transcripts.jsonl"))
    print(f"sweep: {len(episodes)} episodes, {calls:,} LM calls ({calls / max(1, len(episodes)):.0f} per episode), "
          f"transcripts {t_bytes / 1e6:.0f} MB")
    per_method: dict[str, list[int]] = {}
    for r in episodes:
        per_method.setdefault(r["method"], []).append(r["lm_calls"])
    print("  calls per episode: " + ", ".join(f"{m} {sum(v) / len(v):.0f} (max {max(v)})" for m, v in per_method.items()))

    out = args.out or tmp / "view"
    start = time.perf_counter()
    page = build_view([root], out)
    build_s = time.perf_counter() - start
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    chunks = list((out / FILES_DIR).rglob("*.js"))
    data = collect_index(page)
    i = max(range(len(data)), key=lambda k: (data[k]["calls"], -k))
    ep_file, calls_files = out / FILES_DIR / "e" / f"{i}.js", sorted((out / FILES_DIR / "c").glob(f"{i}.*js"))
    print(f"page: built in {build_s:.0f} s (peak RSS {peak:.0f} MB); view.html {page.stat().st_size / 1e3:.0f} kB; "
          f"{len(chunks)} data files, {sum(f.stat().st_size for f in chunks) / 1e6:.0f} MB; the episode with the most calls "
          f"(#{i}, {data[i]['calls']} calls): {ep_file.stat().st_size / 1e3:.0f} kB detail, "
          f"{sum(f.stat().st_size for f in calls_files) / 1e3:.0f} kB requests and answers in {len(calls_files)} file(s)")

    filt = "episodes?domain=cooking&success=false"
    want_filtered = sum(1 for r in episodes if r["domain"] == "cooking" and not r["success"])
    last = data[i]["calls"] - 1
    views = [("overview", "", None), (f"episodes (all {len(data)} rows)", "episodes", len(data)),
             (f"episodes, {filt.split('?')[1]}", filt, want_filtered), (f"episode {i}", f"episode/{i}", None),
             (f"calls of episode {i}", f"episode/{i}/calls", None), (f"call {last} of episode {i} opened", f"episode/{i}/call/{last}", None)]
    profile = tmp / "profile"
    timed_dump(exe, page, "", profile)  # warm the profile and the page cache
    load = os.getloadavg()
    print(f"load time in headless chromium ({Path(exe).name}), median of {args.repeats} (min-max), from navigation start "
          f"to rendered; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores "
          f"(uptime: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}):")
    for name, hash_, rows_wanted in views:
        page_ms, walls = [], []
        for _ in range(args.repeats):
            ms, wall, dom = timed_dump(exe, page, hash_, profile)
            page_ms.append(ms)
            walls.append(wall)
        extra = ""
        if rows_wanted is not None:
            rows = dom.count('class="ep-row')
            per = int(re.search(r'<section id="episodes" data-per="(\d+)"', dom).group(1))
            if rows != min(rows_wanted, per):
                sys.exit(f"bench_view: {hash_}: {rows} rows in the DOM, expected {min(rows_wanted, per)}")
            extra = f"; {rows} rows in the DOM"
        elif "/call" in hash_:
            listed = dom.count('<details class="call')
            answers = dom.count('class="msg role-answer')
            extra = f"; {listed} calls listed, {answers} opened"
        print(f"  {name:<40} {statistics.median(page_ms):7.0f} ms ({min(page_ms):.0f}-{max(page_ms):.0f})"
              f"   browser process {statistics.median(walls):.1f} s{extra}")
    shutil.rmtree(tmp, ignore_errors=True)  # the profile, and the sweep and the page unless given a folder


if __name__ == "__main__":
    main()
