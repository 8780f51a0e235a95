"""The ``redres`` command: ``redres paper`` runs the paper's 3-joint example end to end, ``redres
bench`` times the solvers."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from .reports.bench import run_bench, section_names
from .reports.paper import run_paper

__all__ = ["main"]

PAPER = """\
Solve the example of the paper redres implements (a 3-joint planar arm tracking a circle past an
obstacle, Section 5) end to end: stage 1 by IPOPT and by the paper's steepest descent, with and
without the inequality constraints, then stage 2 (the best initial pose on the self-motion
manifold) made feasible. Prints a table of costs and verdicts; writes the figures and
summary.json to the output folder."""

BENCH = """\
Time the solvers: the paper's example, convergence in N, scaling, the 7-joint arms, stage 2,
peers written by hand. Prints a table and writes the numbers as JSON. A full run takes tens of
minutes; --quick is a smoke run, --only picks sections."""


class _Defaults(argparse.HelpFormatter):
    """Help that shows an option's default where it has one worth showing (not a flag's False)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default not in (None, False, argparse.SUPPRESS) and "%(default)" not in text:
            text += " (default: %(default)s)"
        return text


def _parser() -> argparse.ArgumentParser:
    fmt = _Defaults
    description = "redres: the globally best joint motion of a redundant arm over a whole cyclic task."
    parser = argparse.ArgumentParser(prog="redres", description=description, formatter_class=fmt)
    sub = parser.add_subparsers(dest="command", required=True, metavar="{paper,bench}")
    p = sub.add_parser(
        "paper", help="solve the paper's example end to end", description=PAPER, formatter_class=fmt
    )
    p.add_argument(
        "--out", type=Path, default=Path("redres-paper"), help="folder for the figures and summary.json"
    )
    p.add_argument(
        "--quick", action="store_true", help="a smaller run (N = 50, smaller searches), for a smoke test"
    )
    p.add_argument(
        "--no-progress", action="store_true", help="no progress bars (they show only on a terminal)"
    )
    b = sub.add_parser(
        "bench", help="time the solvers; prints a table, writes JSON", description=BENCH, formatter_class=fmt
    )
    b.add_argument(
        "--out",
        type=Path,
        default=Path("redres-bench") / "bench.json",
        help="JSON file to write (its folder is created)",
    )
    b.add_argument("--quick", action="store_true", help="a smaller run, for a smoke test")
    b.add_argument(
        "--only",
        default=None,
        metavar="SECTION,...",
        help=f"run only these comma-separated sections, of: {', '.join(section_names())} (default: all)",
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``redres`` console script."""
    args = _parser().parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")  # figures are written to files; no window
    if args.command == "paper":
        run_paper(args.out, quick=args.quick, progress=False if args.no_progress else None)
    else:
        run_bench(args.out, quick=args.quick, only=None if args.only is None else args.only.split(","))
    return 0


if __name__ == "__main__":
    sys.exit(main())
