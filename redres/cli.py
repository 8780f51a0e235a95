"""The ``redres`` command: ``redres paper`` (the seed's example end to end) and ``redres bench``."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .reports.bench import run_bench, section_names
from .reports.paper import run_paper

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``redres`` console script."""
    parser = argparse.ArgumentParser(prog="redres", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("paper", help="run the seed paper's example end to end")
    p.add_argument(
        "--out", type=Path, default=Path("redres-paper"), help="output folder (default ./redres-paper)"
    )
    p.add_argument(
        "--quick", action="store_true", help="a smaller run (N = 50, small searches) for a smoke test"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars (else: on a terminal)")
    b = sub.add_parser("bench", help="benchmark the solvers; prints a table and writes JSON")
    b.add_argument("--out", type=Path, default=Path("redres-bench.json"), help="JSON file to write")
    b.add_argument("--quick", action="store_true", help="a smaller run for a smoke test")
    b.add_argument(
        "--only",
        default=None,
        metavar="SECTION,...",
        help=f"run only these sections (of: {', '.join(section_names())})",
    )
    args = parser.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")  # figures are written to files; no window
    if args.command == "paper":
        run_paper(args.out, quick=args.quick, progress=False if args.no_progress else None)
    else:
        run_bench(args.out, quick=args.quick, only=None if args.only is None else args.only.split(","))
    return 0


if __name__ == "__main__":
    sys.exit(main())
