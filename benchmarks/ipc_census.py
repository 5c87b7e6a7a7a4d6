"""Census of a folder of IPC domain folders: which ones `ip-validate --batch` reads, and whether its
verdicts agree with unified-planning's on Fast Downward's plans and three mutations of each.

    .venv/bin/python benchmarks/ipc_census.py /tmp/ipc [-n 3] [--repo DIR] [--json out.json] [--findings F] [--skip a,b]

For every domain folder under the given folder (as potassco/pddl-instances lays them out: ``domain.pddl``
and problem files beside it or in ``instances/``, or one domain file per problem: ``domains/domain-N.pddl``
for ``instances/instance-N.pddl``, ``pNN-domain.pddl`` or ``domain-pNN.pddl`` for ``pNN.pddl``), the ``-n``
smallest problems (by file size) are planned with Fast Downward (``up-fast-downward``'s driver, ``--alias
lama-first --overall-time-limit 30s``; plans are cached by the files' content in ``--cache``), each plan is
mutated (middle step dropped, the two middle steps swapped, last step dropped), and all of them are judged in
one ``ip-validate --batch`` process and by unified-planning's ``sequential_plan_validator``.

Printed: domains read / refused (refusal reasons grouped), plans Fast Downward found, verdicts agreeing /
disagreeing (each disagreement listed), plans unified-planning cannot read, internal errors and tracebacks
(must be 0), and the time of each part. ``--repo DIR`` judges with the ``ip_runtime`` of another checkout
(``PYTHONPATH=DIR``), e.g. a branch's worktree, in this interpreter.
"""

from __future__ import annotations

import argparse
import collections
import hashlib
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

os.environ.setdefault("LITELLM_LOCAL_MODEL_COST_MAP", "True")

FD_ARGS = ["--overall-time-limit", "30s", "--alias", "lama-first"]


# ------------------------------------------------------------------------------------------ the corpus
def _pddl(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() == ".pddl")


def pairs(folder: Path) -> list[tuple[Path, Path]]:
    """(domain file, problem file) for every problem of one domain folder."""
    files = _pddl(folder) + (_pddl(folder / "instances") if (folder / "instances").is_dir() else [])
    domains_dir = folder / "domains"
    by_name = {p.name.lower(): p for p in files}
    shared = by_name.get("domain.pddl")
    out = []
    for p in files:
        low = p.name.lower()
        stem = p.stem.lower()
        if "domain" in low:
            continue
        own = None
        for cand in (f"{stem}-domain.pddl", f"domain-{stem}.pddl", f"domain_{stem}.pddl", f"{stem}_domain.pddl"):
            if cand in by_name:
                own = by_name[cand]
        m = re.fullmatch(r"instance-(\d+)", stem)
        if own is None and m and domains_dir.is_dir() and (domains_dir / f"domain-{m.group(1)}.pddl").is_file():
            own = domains_dir / f"domain-{m.group(1)}.pddl"
        d = own or shared
        if d is not None:
            out.append((d, p))
    return out


def smallest(folder: Path, n: int) -> list[tuple[Path, Path]]:
    return sorted(pairs(folder), key=lambda dp: (dp[1].stat().st_size, dp[1].name))[:n]


def mutations(lines: list[str]) -> list[tuple[str, list[str]]]:
    out: list[tuple[str, list[str]]] = []
    n = len(lines)
    if n >= 1:
        m = n // 2
        out.append(("drop-middle", lines[:m] + lines[m + 1 :]))
    if n >= 2:
        i = max(0, n // 2 - 1)
        p = list(lines)
        p[i], p[i + 1] = p[i + 1], p[i]
        if p != lines:
            out.append(("swap-middle", p))
        out.append(("drop-last", lines[:-1]))
    return out


def plan_lines(text: str) -> list[str]:
    return [ln.split(";", 1)[0].strip() for ln in text.splitlines() if ln.split(";", 1)[0].strip()]


# ---------------------------------------------------------------------------------------- Fast Downward
def fd_driver() -> Path | None:
    try:
        import up_fast_downward
    except ImportError:
        return None
    p = Path(up_fast_downward.__file__).parent / "downward" / "fast-downward.py"
    return p if p.is_file() else None


def fd_plan(domain: Path, problem: Path, cache: Path) -> tuple[str | None, str, float]:
    """(plan text or None, why not, seconds) from Fast Downward, cached by the two files' contents."""
    key = hashlib.sha256(domain.read_bytes() + b"\0" + problem.read_bytes()).hexdigest()[:24]
    hit = cache / f"{key}.plan"
    miss = cache / f"{key}.none"
    if hit.is_file():
        return hit.read_text(), "", 0.0
    if miss.is_file():
        return None, miss.read_text(), 0.0
    driver = fd_driver()
    if driver is None:
        return None, "up-fast-downward is not installed", 0.0
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "plan"
        t0 = time.perf_counter()
        try:
            proc = subprocess.run([sys.executable, str(driver), "--plan-file", str(out), *FD_ARGS,
                                   str(domain.resolve()), str(problem.resolve())],
                                  capture_output=True, text=True, timeout=120, cwd=tmp)
            rc, log = proc.returncode, proc.stdout + proc.stderr
        except subprocess.TimeoutExpired:
            rc, log = -1, "timeout"
        dt = time.perf_counter() - t0
        if out.is_file():
            text = out.read_text()
            hit.write_text(text)
            return text, "", dt
    why = _fd_reason(rc, log)
    miss.write_text(why)
    return None, why, dt


def _fd_reason(rc: int, log: str) -> str:
    if rc == -1:
        return "timeout (120 s)"
    for pat in (r"(Encountered declaration of type[^\n]*)", r"(Undefined[^\n]*)", r"(Got: [^\n]*)",
                r"(Could not parse[^\n]*)", r"(unsupported[^\n]*)", r"(time limit has been reached)",
                r"(Search stopped without finding a solution)", r"(Completely explored state space[^\n]*)"):
        m = re.search(pat, log, re.I)
        if m:
            return f"exit {rc}: {m.group(1).strip()[:150]}"
    return f"exit {rc}"


# -------------------------------------------------------------------------------------- unified-planning
_UP_READER = None


def up_read(domain: Path, problem: Path):
    global _UP_READER
    from unified_planning.shortcuts import get_environment

    env = get_environment()
    env.credits_stream = None
    env.error_used_name = False
    if _UP_READER is None:
        from unified_planning.io import PDDLReader

        _UP_READER = PDDLReader(env)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _UP_READER.parse_problem(str(domain), str(problem))


def up_valid(problem, lines: list[str]) -> bool:
    from unified_planning.engines import ValidationResultStatus
    from unified_planning.shortcuts import PlanValidator

    plan = _UP_READER.parse_plan_string(problem, "\n".join(lines) + "\n")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with PlanValidator(name="sequential_plan_validator") as v:
            return v.validate(problem, plan).status == ValidationResultStatus.VALID


# ----------------------------------------------------------------------------------------------- report
def reason(msg: str) -> str:
    """A refusal message without paths, line numbers and quoted names, to group alike ones."""
    msg = re.sub(r"\S*/", "", msg)
    msg = re.sub(r"\S+\.(?:pddl|PDDL)(?::\d+)?:?", "", msg)
    msg = re.sub(r"'[^']*'", "'…'", msg)
    msg = re.sub(r"\btokens \[.*", "tokens […]", msg)
    return " ".join(msg.split())[:140]


def run_batch(rows: list[dict], repo: str | None) -> tuple[list[dict], str, float]:
    with tempfile.TemporaryDirectory() as tmp:
        manifest = Path(tmp) / "manifest.jsonl"
        manifest.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")
        env = dict(os.environ, LITELLM_LOCAL_MODEL_COST_MAP="True")
        if repo:
            env["PYTHONPATH"] = str(Path(repo).resolve())
            env["PYTHONDONTWRITEBYTECODE"] = "1"  # read another checkout, never write into it
        code = "import sys; from ip_runtime.cli.validate import main; sys.exit(main(sys.argv[1:]))"
        t0 = time.perf_counter()
        # cwd: the temporary folder, so that `python -c` does not import the checkout it was started in
        proc = subprocess.run([sys.executable, "-c", code, "--batch", str(manifest)], capture_output=True,
                              text=True, env=env, timeout=3600, cwd=tmp)
        dt = time.perf_counter() - t0
    out = []
    for line in proc.stdout.splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            pass
    return out, proc.stderr, dt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("corpus", help="a folder of IPC domain folders")
    ap.add_argument("-n", type=int, default=3, help="smallest problems per domain (3)")
    ap.add_argument("--repo", help="judge with the ip_runtime of this checkout (PYTHONPATH)")
    ap.add_argument("--cache", default=str(Path(tempfile.gettempdir()) / "ipc-census-plans"),
                    help="Fast Downward plan cache (default: $TMPDIR/ipc-census-plans)")
    ap.add_argument("--json", help="write every row (id, verdicts, errors) and the totals to this file")
    ap.add_argument("--findings", help="append disagreements and refusal groups to this file")
    ap.add_argument("--skip", default="", help="comma-separated domain folder names to leave out")
    a = ap.parse_args(argv)
    corpus = Path(a.corpus)
    if not corpus.is_dir():
        print(f"ipc_census: error: {corpus}: not a folder", file=sys.stderr)
        return 2
    cache = Path(a.cache)
    cache.mkdir(parents=True, exist_ok=True)
    skip = {x.strip() for x in a.skip.split(",") if x.strip()}
    doms = sorted(p for p in corpus.iterdir() if p.is_dir() and p.name not in skip and pairs(p))
    t_all = time.perf_counter()

    # 1. plans
    t_fd, rows, meta, fd_fail = 0.0, [], {}, collections.Counter()
    planned = 0
    for d in doms:
        for dom, prob in smallest(d, a.n):
            text, why, dt = fd_plan(dom, prob, cache)
            t_fd += dt
            if text is None:
                fd_fail[why] += 1
                continue
            planned += 1
            lines = plan_lines(text)
            for kind, v in [("fd", lines), *mutations(lines)]:
                rid = f"{d.name}/{prob.name}/{kind}"
                rows.append({"id": rid, "domain": str(dom.resolve()), "problem": str(prob.resolve()),
                             "plan_text": "".join(f"{x}\n" for x in v)})
                meta[rid] = (d.name, dom, prob, kind, v)

    # 2. ip-validate --batch, one process
    results, batch_err, t_batch = run_batch(rows, a.repo)
    ours = {r.get("id"): r for r in results}

    # 3. unified-planning
    t0 = time.perf_counter()
    up_cache: dict[tuple[Path, Path], object] = {}
    up_verdict: dict[str, bool | None] = {}
    up_refusals = collections.Counter()
    up_failures = collections.Counter()  # UP read the files but raised while validating a plan
    for rid, (_, dom, prob, _, v) in meta.items():
        key = (dom, prob)
        if key not in up_cache:
            try:
                up_cache[key] = up_read(dom, prob)
            except Exception as exc:  # noqa: BLE001 - UP refusing a file: no reference for it
                up_cache[key] = exc
                up_refusals[f"{type(exc).__name__}: {reason(str(exc))[:90]}"] += 1
        p = up_cache[key]
        if isinstance(p, Exception):
            up_verdict[rid] = None
            continue
        try:
            up_verdict[rid] = up_valid(p, v)
        except Exception as exc:  # noqa: BLE001 - e.g. an uninitialised total-cost (IPC-2014 tetris)
            up_verdict[rid] = None
            up_failures[f"{meta[rid][0]}: {type(exc).__name__}: ...{' '.join(str(exc).split())[-90:]}"] += 1
    t_up = time.perf_counter() - t0

    # 4. tally
    per_domain: dict[str, list[str | None]] = collections.defaultdict(list)
    agree = disagree = no_up = internal = missing = 0
    disagreements, refusal_groups = [], collections.defaultdict(set)
    for rid, (dname, dom, prob, kind, v) in meta.items():
        r = ours.get(rid)
        if r is None:
            missing += 1
            continue
        err = r.get("error")
        per_domain[dname].append(err)
        if err:
            if "internal error" in err:
                internal += 1
            refusal_groups[reason(err)].add(dname)
            continue
        u = up_verdict.get(rid)
        if u is None:
            no_up += 1
        elif bool(r["valid"]) == u:
            agree += 1
        else:
            disagree += 1
            disagreements.append(f"{dname}/{prob.name} {kind}: ours {'valid' if r['valid'] else 'invalid'}, "
                                 f"UP {'valid' if u else 'invalid'} (first failure {r.get('first_failure')})")
    read = sorted(d for d, errs in per_domain.items() if any(e is None for e in errs))
    refused = sorted(d for d, errs in per_domain.items() if all(e for e in errs))
    tracebacks = batch_err.count("Traceback")
    up_read_domains = sorted({meta[rid][0] for rid, u in up_verdict.items() if u is not None})

    print(f"corpus {corpus}: {len(doms)} domain folders, {a.n} smallest problems each; judged by "
          f"{'the ip_runtime of ' + a.repo if a.repo else 'this checkout'}")
    print(f"Fast Downward: {planned} plans; {sum(fd_fail.values())} problems without one")
    for why, k in fd_fail.most_common():
        print(f"  {k:4d}  {why}")
    print(f"domains read by ip-validate: {len(read)}; refused: {len(refused)} "
          f"(of {len(per_domain)} with a Fast Downward plan); unified-planning read {len(up_read_domains)}")
    print("refusals (bad-input lines), grouped:")
    for msg, ds in sorted(refusal_groups.items(), key=lambda kv: -len(kv[1])):
        print(f"  {len(ds):3d} domains  {msg}   [{', '.join(sorted(ds)[:6])}{' …' if len(ds) > 6 else ''}]")
    print(f"verdicts: {agree} agree with unified-planning, {disagree} disagree, {no_up} without a UP verdict "
          f"(UP cannot read the files, or raised while validating), {missing} lines missing from the batch output")
    for line in disagreements:
        print(f"  DISAGREE {line}")
    if up_refusals:
        print("unified-planning refused (problems):")
        for msg, k in up_refusals.most_common(8):
            print(f"  {k:4d}  {msg}")
    if up_failures:
        print("unified-planning raised while validating (plans):")
        for msg, k in up_failures.most_common(8):
            print(f"  {k:4d}  {msg}")
    print(f"internal errors: {internal}; tracebacks: {tracebacks}")
    print(f"time: Fast Downward {t_fd:.1f} s (uncached runs), ip-validate --batch {t_batch:.1f} s for "
          f"{len(rows)} plans, unified-planning {t_up:.1f} s, total {time.perf_counter() - t_all:.1f} s")
    if a.json:
        Path(a.json).write_text(json.dumps({
            "corpus": str(corpus), "repo": a.repo, "domains": len(doms), "planned": planned,
            "read": read, "refused": refused, "agree": agree, "disagree": disagree, "no_up": no_up,
            "internal": internal, "tracebacks": tracebacks, "disagreements": disagreements,
            "refusals": {m: sorted(ds) for m, ds in refusal_groups.items()}, "fd_failures": dict(fd_fail),
            "rows": [{**{k: ours.get(rid, {}).get(k) for k in ("valid", "first_failure", "error")},
                      "id": rid, "up": up_verdict.get(rid)} for rid in meta],
        }, indent=1))
    if a.findings:
        who = a.repo or "this checkout"
        with open(a.findings, "a", encoding="utf-8") as f:
            for line in disagreements:
                f.write(f"- [ipcdata census, {who}] {line}\n")
            for msg, ds in sorted(refusal_groups.items(), key=lambda kv: -len(kv[1])):
                f.write(f"- [ipcdata census, {who}] refused in {len(ds)} domains ({', '.join(sorted(ds))}): {msg}\n")
    return 1 if (disagree or internal or tracebacks) else 0


if __name__ == "__main__":
    sys.exit(main())
