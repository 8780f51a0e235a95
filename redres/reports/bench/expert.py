"""``redres bench`` section ``expert``: redres against a CasADi expert's 7-dof formulation.

The expert (:mod:`redres.reports.expert`: its own Franka DH kinematics, plain multiple shooting with
u_k ∈ ℝⁿ constant per interval and the node constraint J(θ_k)u_k = 0, order 2 in N; and its
``tracking`` variant, the best of its formulations) against redres, each at the N it needs to be
within 1e-4 of the N → ∞ limit (:data:`EXPERT_N`, measured in ``EXPERT_NOTES.md``), every number
the median of fresh processes run in turn, timed from after the imports to Q* in hand:

- redres on an empty kernel cache (the first solve also starts the background compile, waited
  for after the run, untimed), the next process on that cache, and on kernels compiled before;
- the expert interpreted, and from its whole NLP compiled once into one library per problem and N.

Compiled libraries and kernels are kept in ``$REDRES_CACHE/bench`` (compiled once; a rerun reuses
them). Skipped when quick.
"""

from __future__ import annotations

from pathlib import Path

from ...solvers.kernels import cache_dir
from ..expert.timing import benchmark
from .common import Report, load_average

__all__ = ["EXPERT_N", "bench_expert", "expert_table"]

#: The N within 1e-4 of the limit, per problem: redres, the expert (``null``) and its ``tracking``.
EXPERT_N = {
    "panda": {"redres": 13, "null": 20, "tracking": 15},
    "panda_pose": {"redres": 12, "null": 18, "tracking": 16},
}
#: The table's columns: (header, mode of :func:`~redres.reports.expert.timing.benchmark`, N's key).
COLUMNS = (
    ("redres empty cache", "redres/cold", "redres"),
    ("expert interpreted", "expert/null", "null"),
    ("redres kernels cached", "redres/cached", "redres"),
    ("expert compiled NLP", "expert/null/compiled", "null"),
    ("redres, next process", "redres/second", "redres"),
    ("expert tracking, interpreted", "expert/tracking", "tracking"),
    ("expert tracking, compiled", "expert/tracking/compiled", "tracking"),
)


def bench_expert(rep: Report, repeats: int = 3) -> None:
    """The expert peer beside redres on both Panda problems (see the module docstring)."""
    if rep.quick:
        return
    rep.data["expert"] = {}
    folder = Path(cache_dir()) / "bench"
    for problem, Ns in EXPERT_N.items():
        runs = [(mode, Ns[which]) for _, mode, which in COLUMNS]
        res = benchmark(problem, runs, repeats=repeats, cache_dir=folder)
        entry = {"load_before": load_average()} | res
        rep.data["expert"][problem] = entry
        for header, mode, which in COLUMNS:
            runs = res[f"{mode}@{Ns[which]}"]["runs"]
            med = res[f"{mode}@{Ns[which]}"]["median"]
            loads = [r["load"][0] for r in runs if r.get("load")]
            rep.row(
                f"expert {problem}: {header}",
                f"{med['after_imports_to_cost']:6.3f} s after imports ({med['wall']:5.2f} s whole process), "
                f"N = {Ns[which]}, {runs[0]['iterations']} it, load {min(loads):.1f}–{max(loads):.1f}",
            )
    for line in expert_table(rep.data["expert"]):
        print(line)


def expert_table(data: dict) -> list[str]:
    """The Markdown table of :func:`bench_expert`'s data: seconds from after the imports to Q*
    (medians) with an empty cache, interpreted, cached and compiled, and redres's ratios to the
    expert's."""

    def at(problem, mode, which):
        return data[problem][f"{mode}@{EXPERT_N[problem][which]}"]

    head = [h for h, _, _ in COLUMNS[:4]]
    lines = [
        "| | " + " | ".join(head) + " | empty / interpreted | cached / compiled | load |",
        "|---" * 8 + "|",
    ]
    for problem in data:
        t = [at(problem, mode, which)["median"]["after_imports_to_cost"] for _, mode, which in COLUMNS[:4]]
        loads = [r["load"][0] for _, mode, which in COLUMNS[:4] for r in at(problem, mode, which)["runs"]]
        name = "panda_problem()" if problem == "panda" else "panda_pose_problem()"
        lines.append(
            f"| `{name}` | "
            + " | ".join(f"{x:.3f} s" for x in t)
            + f" | {t[0] / t[1]:.2f}× | {t[2] / t[3]:.2f}× | "
            f"{min(loads):.1f}–{max(loads):.1f} |"
        )
    return lines
