"""Load time of the run viewer on a sweep of the paper's size, in a real headless Chromium (prints figures).

    .venv/bin/python benchmarks/bench_view.py [--sweep DIR] [--count 20] [--repeats 5]

1. Makes (or reuses, when DIR already holds it) a synthetic sweep of the paper's size with the scripted
   engine of the tests (tests/fakes.py, simulator-backed, with deterministic mistakes so that episodes
   re-plan): 3 domains x N in {3, 4} x `count` problems x 4 methods = 480 episodes at count=20, every
   one a real `ip_runtime.runner.run`, so records and transcripts are what `ip-run` writes.
2. Writes the page (`ip_runtime.view.build_view`) and reports its sizes.
3. Opens it in Debian's chromium (`--headless --dump-dom`), `--repeats` times per view, and reads the
   page's own clock from the DOM: milliseconds from navigation start until the view is rendered
   (`data-since-start-ms`: parsing the inline data, building the tables), for the Overview, the
   Episodes table (all rows) and the biggest episode (its data file loaded by a <script> tag), and the
   calls of that episode. The browser's start-up is not part of it (reported apart, as process wall time).
"""

from __future__ import annotations

import argparse
import os
import re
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
    args = parser.parse_args()
    exe = chromium()

    import logging

    logging.disable(logging.WARNING)
    from ip_runtime.records import read_jsonl
    from ip_runtime.view import FILES_DIR, build_view
    from synthetic_runs import make_sweep

    tmp = Path(tempfile.mkdtemp(prefix="bench-view-"))
    root = args.sweep or tmp / "sweep"
    if not sweep_complete(root):
        start = time.perf_counter()
        make_sweep(root, count=args.count)
        print(f"synthetic sweep: made in {time.perf_counter() - start:.0f} s -> {root}")
    episodes = [r for f in sorted(root.rglob("episodes.jsonl")) for r in read_jsonl(f)]
    calls = sum(1 for f in sorted(root.rglob("transcripts.jsonl")) for _ in read_jsonl(f))
    t_bytes = sum(f.stat().st_size for f in root.rglob("transcripts.jsonl"))
    print(f"sweep: {len(episodes)} episodes, {calls:,} LM calls, transcripts {t_bytes / 1e6:.0f} MB")

    out = tmp / "view"
    start = time.perf_counter()
    page = build_view([root], out)
    build_s = time.perf_counter() - start
    chunks = list((out / FILES_DIR).rglob("*.js"))
    biggest_ep = max((out / FILES_DIR / "e").glob("*.js"), key=lambda f: f.stat().st_size)
    biggest_calls = max((out / FILES_DIR / "c").glob("*.js"), key=lambda f: f.stat().st_size)
    print(f"page: built in {build_s:.1f} s; view.html {page.stat().st_size / 1e3:.0f} kB inline; {len(chunks)} data files, "
          f"{sum(f.stat().st_size for f in chunks) / 1e6:.0f} MB; biggest episode file {biggest_ep.stat().st_size / 1e3:.0f} kB, "
          f"biggest calls file {biggest_calls.stat().st_size / 1e3:.0f} kB")

    i = int(biggest_calls.stem)
    views = [("overview", ""), ("episodes (all rows)", "episodes"), (f"episode {i}", f"episode/{i}"),
             (f"calls of episode {i}", f"episode/{i}/calls")]
    profile = tmp / "profile"
    timed_dump(exe, page, "", profile)  # warm the profile and the page cache
    print(f"load time in headless chromium ({Path(exe).name}), median of {args.repeats} (min-max), "
          f"from navigation start to rendered; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores:")
    for name, hash_ in views:
        page_ms, walls = [], []
        for _ in range(args.repeats):
            ms, wall, dom = timed_dump(exe, page, hash_, profile)
            page_ms.append(ms)
            walls.append(wall)
        rows = dom.count('class="ep-row') if hash_ == "episodes" else None
        extra = f"; {rows} rows in the DOM" if rows is not None else ""
        print(f"  {name:<28} {statistics.median(page_ms):7.0f} ms ({min(page_ms):.0f}-{max(page_ms):.0f})"
              f"   browser process {statistics.median(walls):.1f} s{extra}")
    shutil.rmtree(tmp / "profile", ignore_errors=True)
    if not args.sweep:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
