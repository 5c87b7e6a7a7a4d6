"""``ip-view RUN_DIR... [--out DIR]``: the run viewer, one static page for runs or a sweep.

Writes ``view.html`` and its data folder ``view_files/`` into ``--out`` (default: the run directory when
one is given, ``./view`` for several) and prints the page's path. The page opens from disk in any
browser: no server, no network.
"""

from __future__ import annotations

import argparse
import sys

from ip_runtime.cli.common import cli_main

__all__ = ["main", "view_main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ip-view",
        description="A static page to browse runs: the report's tables, the episodes with filters, every attempt "
        "step by step beside the simulator's truth, and each LM call.",
    )
    p.add_argument("run_dirs", nargs="+", metavar="RUN_DIR", help="a run or sweep directory (searched recursively)")
    p.add_argument("--out", metavar="DIR", help="where to write view.html (default: RUN_DIR, or ./view for several)")
    p.add_argument("--title", help="the page's title")
    return p


def view_main(argv: list[str]) -> int:
    from ip_runtime.view import build_view

    args = _parser().parse_args(argv)
    page = build_view(args.run_dirs, args.out, args.title)
    print(page)
    return 0


def main(argv: list[str] | None = None) -> int:
    return cli_main(view_main, argv, prog="ip-view")


if __name__ == "__main__":
    sys.exit(main())
