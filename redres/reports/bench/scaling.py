"""``redres bench`` sections: scaling with N and with the number of joints, and the Panda."""

from __future__ import annotations

import numpy as np

from ... import examples
from ...solvers.direct import solve_direct
from ...solvers.indirect import solve_indirect
from .common import Report, timed

__all__ = ["bench_panda", "bench_scaling_N", "bench_scaling_n"]


def bench_scaling_N(rep: Report) -> None:
    """One constrained paper solve (build included) against the number of intervals N."""
    Ns = (50, 100, 200) if rep.quick else (50, 100, 200, 400, 800)
    rep.data["scaling_N"] = []
    for N in Ns:
        sol, t = timed(solve_direct, examples.paper_problem(True, N=N))
        rep.data["scaling_N"].append({"N": N, "time": t, "iterations": sol.iterations, "cost": sol.cost})
        rep.row(f"scaling: solve_direct constrained, N = {N}", f"{t:7.3f} s, {sol.iterations} it")
    ts = np.array([e["time"] for e in rep.data["scaling_N"]])
    slope = float(np.polyfit(np.log(Ns), np.log(ts), 1)[0])
    rep.data["scaling_N_exponent"] = slope
    rep.row("scaling: fitted exponent of time ~ N^p", f"{slope:7.2f}")


def bench_scaling_n(rep: Report) -> None:
    """Planar arms of n links: direct and L-BFGS, build included."""
    rep.data["scaling_n"] = []
    for n in (3, 5) if rep.quick else (3, 5, 10, 20):
        p = examples.planar_problem(n)
        d_sol, t_d = timed(solve_direct, p)
        l_sol, t_l = timed(solve_indirect, p, "lbfgs")
        rep.data["scaling_n"].append(
            {"n": n, "direct": t_d, "lbfgs": t_l, "cost_direct": d_sol.cost, "cost_lbfgs": l_sol.cost}
        )
        rep.row(
            f"scaling: planar arm n = {n}", f"direct {t_d:7.3f} s, lbfgs {t_l:7.3f} s, Q* = {d_sol.cost:.5f}"
        )


def bench_panda(rep: Report) -> None:
    """The Franka Panda (n = 7, m = 3): direct and L-BFGS, build included."""
    pp = examples.panda_problem(True, N=25 if rep.quick else 50)
    pd, t_pd = timed(solve_direct, pp)
    pl, t_pl = timed(solve_indirect, pp, "lbfgs")
    rep.data["panda"] = {
        "N": pp.N,
        "direct": t_pd,
        "lbfgs": t_pl,
        "cost_direct": pd.cost,
        "cost_lbfgs": pl.cost,
        "iterations_direct": pd.iterations,
        "iterations_lbfgs": pl.iterations,
    }
    rep.row(
        f"panda (n = 7, m = 3), N = {pp.N}",
        f"direct {t_pd:7.3f} s ({pd.iterations} it), lbfgs {t_pl:7.3f} s "
        f"({pl.iterations} it), Q* = {pd.cost:.5f} / {pl.cost:.5f}",
    )
