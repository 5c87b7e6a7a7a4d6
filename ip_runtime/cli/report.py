"""``ip-report RUN_DIR... [--out DIR]``: the tables and the plot of one or many runs or sweeps.

Reads every ``episodes.jsonl`` under the given directories (a Hydra sweep directory holds one per job),
counts each episode once, and writes ``report.md``, ``table1.csv``, ``table2.csv``, ``steps.csv``,
``cost.csv``, ``attempts.csv`` and ``attempts.png`` into ``--out`` (default: the run directory when one
is given, ``./report`` for several). The Markdown is printed too. ``--html`` also writes the run viewer
(``view.html`` and ``view_files/``, as ``ip-view`` does) into the same folder.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ip_runtime.cli._common import cli_main
from ip_runtime.errors import OutputError

__all__ = ["main", "report_main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ip-report",
        description="Success rate (Table I), self-correction accuracy (Table II), planning attempts (Fig. 4), "
        "the validator's per-step confusion against the simulator, and cost, with 95%% Wilson intervals.",
    )
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="a run or sweep directory (searched recursively)")
    p.add_argument("--out", metavar="DIR", help="where to write the report (default: RUN_DIR, or ./report for several)")
    p.add_argument("-q", "--quiet", action="store_true", help="do not print the Markdown")
    p.add_argument("--html", action="store_true", help="also write the run viewer, view.html (opens from disk)")
    return p


def report_main(argv: list[str]) -> int:
    from ip_runtime.report import build_report, load_record_set
    from ip_runtime.report_render import render_markdown, write_report

    args = _parser().parse_args(argv)
    found = load_record_set(args.run_dirs)
    out = Path(args.out) if args.out else Path(args.run_dirs[0]) if len(args.run_dirs) == 1 else Path("report")
    rep = build_report(found.records, sources=args.run_dirs, superseded=found.superseded)
    try:
        paths = write_report(rep, out)
    except OSError as exc:  # --out an existing file, a read-only place, a full disk
        raise OutputError.of(exc, exc.filename or out, "cannot write the report") from None
    if not args.quiet:
        print(render_markdown(rep, image=None))
    not_run = f" ({rep.not_run} not run: infrastructure errors)" if rep.not_run else ""
    print(f"ip-report: {rep.episodes} episodes{not_run} -> {paths['report.md'].parent}", file=sys.stderr)
    if args.html:
        from ip_runtime.view import build_view

        try:
            page = build_view(args.run_dirs, out)
        except OSError as exc:
            raise OutputError.of(exc, exc.filename or out, "cannot write the viewer") from None
        print(f"ip-report: viewer -> {page}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli_main(report_main, argv, prog="ip-report")


if __name__ == "__main__":
    sys.exit(main())
