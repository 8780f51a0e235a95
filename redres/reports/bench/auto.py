"""``redres bench`` section ``auto``: the default stage-2 search (``method="auto"``) per example."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

from ... import examples
from ...drivers.stage2.search import search_initial_pose
from ...solvers.kernels import compile_kernels
from .common import Report, timed

__all__ = ["bench_auto"]

#: The examples of the section: the paper's (n − m = 1, closed form), a planar 4R (n − m = 2), the
#: Panda's point task (n − m = 4) and its pose task (n − m = 1, traced), each with the dense
#: search its default is checked against (four times its count, or the paper's 72-point grid);
#: quick runs the first, without the dense search.
AUTO_EXAMPLES = (
    ("paper_problem()", lambda: examples.paper_problem(), {"method": "grid", "grid_points": 72}),
    (
        "planar_problem(4, True, N=40)",
        lambda: examples.planar_problem(4, True, N=40),
        {"method": "multistart", "starts": 96},
    ),
    ("panda_problem()", lambda: examples.panda_problem(), {"method": "multistart", "starts": 96}),
    ("panda_pose_problem()", lambda: examples.panda_pose_problem(), {"method": "sweep", "evaluations": 64}),
)


def bench_auto(rep: Report) -> None:
    """The default search of each example on two threads, kernels compiled first: the method
    ``auto`` chose, evaluations (capped: stopped at their iteration cap), seconds, the penalized
    optimum, the answer (its Q*, whether it is feasible and how it was made so), whether its count
    resolves it (:mod:`~redres.drivers.stage2.resolution`) and, except quick, the answer of a
    dense search beside it (the default counts must reach it)."""
    rep.data["stage2_auto"] = {}
    for name, make, dense in AUTO_EXAMPLES[:1] if rep.quick else AUTO_EXAMPLES:
        pb = make()
        _, t_compile = timed(compile_kernels, pb)
        with ThreadPoolExecutor(2) as ex:
            res, t = timed(search_initial_pose, pb, executor=ex, progress=False)
        s = res.summary()
        entry = {k: s[k] for k in ("method", "evaluations", "computed", "capped", "best_cost", "feasible")}
        entry |= {
            "seconds": t,
            "compile_s": t_compile,
            "best_origin": s["best_origin"],
            "penalized_cost": s["penalized_cost"],
            "penalized_feasible": s["penalized_feasible"],
            "resolved": s["resolved"],
        }
        reference = ""
        if not rep.quick:
            with ThreadPoolExecutor(2) as ex:
                ref, t_ref = timed(search_initial_pose, pb, executor=ex, progress=False, **dense)
            entry["dense"] = {
                **dense,
                "best_cost": float(ref.best.cost),
                "feasible": ref.feasible,
                "seconds": t_ref,
            }
            gap = 100 * (s["best_cost"] / float(ref.best.cost) - 1)
            count = ", ".join(f"{k}={v}" for k, v in dense.items() if k != "method")
            reference = (
                f"; dense {dense['method']} ({count}) {t_ref:.1f} s: Q* = {float(ref.best.cost):.7f}, "
                f"default {gap:+.3f} %"
            )
        rep.data["stage2_auto"][name] = entry
        rep.row(
            f"stage 2 auto: {name}",
            f"{s['method']}, {s['evaluations']} evaluations ({s['computed']} solved, {s['capped']} capped), "
            f"{t:.1f} s: Q* = {s['best_cost']:.7f} {'feasible' if s['feasible'] else 'NOT feasible'} "
            f"({s['best_origin']}, {'resolved' if s['resolved'] else 'NOT resolved'}); penalized optimum "
            f"{s['penalized_cost']:.7f} ({'feasible' if s['penalized_feasible'] else 'infeasible'})"
            + reference,
        )
