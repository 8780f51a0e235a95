"""``redres bench`` sections on the paper's example: the solvers, stage 2, and a hand-written Opti peer."""

from __future__ import annotations

import time
from typing import Any

import casadi as ca
import numpy as np

from ... import examples
from ...drivers.stage2.search import search_initial_pose
from ...solvers.direct import solve_direct
from ...solvers.indirect import solve_indirect
from .common import Report, time_to, timed

__all__ = ["bench_paper", "bench_peer", "opti_peer"]


def opti_peer(problem, ipopt_options: dict | None = None) -> tuple[float, float, int, str]:
    """The same problem written by hand the way CasADi's direct multiple-shooting example does.

    ``Opti`` variables for the states (θ and θ_{n+1}) and the controls, one RK4 step Function
    (the running cost integrated as an extra state) applied on each interval in a Python loop,
    IPOPT with default options. It builds its own expressions; nothing of redres's Model is used.

    Returns:
        ``(total seconds including the build, cost, iterations, status)``.
    """
    t_start = time.perf_counter()
    pb = problem
    n, N, h = pb.n, pb.N, pb.h
    th, u, t = ca.MX.sym("th", n), ca.MX.sym("u", n), ca.MX.sym("t")
    x = pb.robot.forward_kinematics(th)
    J = ca.jacobian(x, th)
    Jp = ca.pinv(J)
    g = Jp @ pb.task.velocity(t) + (ca.MX.eye(n) - Jp @ J) @ u
    lo, hi = pb.joint_limits
    r = [th - hi, lo - th] + [o.residual(pb.robot, th) for o in pb.obstacles]
    ge = ca.sum1(ca.DM(pb.state_penalty_weights) * ca.fmax(ca.vertcat(*r), 0) ** 2)
    vlo, vhi = pb.velocity_limits
    L = (
        0.5 * ca.dot(g, g)
        + pb.pose_weight / ca.sqrt(ca.det(J @ J.T))
        + 0.5 * ca.sum1(ca.DM(pb.velocity_penalty_weights) * ca.fmax(ca.vertcat(g - vhi, vlo - g), 0) ** 2)
    )
    f = ca.Function("f", [th, u, t], [ca.vertcat(g, ge, L)])
    X = ca.MX.sym("X", n + 2)
    k1 = f(X[:n], u, t)
    k2 = f(X[:n] + h / 2 * k1[:n], u, t + h / 2)
    k3 = f(X[:n] + h / 2 * k2[:n], u, t + h / 2)
    k4 = f(X[:n] + h * k3[:n], u, t + h)
    F = ca.Function("F", [X, u, t], [X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    opti = ca.Opti()
    S = opti.variable(n + 1, N + 1)
    U = opti.variable(n, N)
    cost = ca.MX(0)
    for k in range(N):
        nxt = F(ca.vertcat(S[:, k], 0), U[:, k], pb.t[k])
        opti.subject_to(S[:, k + 1] == nxt[: n + 1])
        cost += nxt[n + 1]
    d = S[:n, N] - S[:n, 0]
    cost += 0.5 * ca.dot(d, ca.DM(pb.periodic_weights) * d) + 0.5 * pb.state_terminal_weight * S[n, N] ** 2
    theta0 = pb.start_pose()
    opti.subject_to(S[:n, 0] == theta0)
    opti.set_initial(S[:n, :], np.tile(theta0[:, None], (1, N + 1)))  # θ = 0 is singular
    opti.subject_to(S[n, 0] == 0)
    opti.minimize(cost)
    options: dict[str, Any] = {"print_level": 0, "sb": "yes"} | dict(ipopt_options or {})
    opti.solver("ipopt", {"print_time": False}, options)
    try:
        sol = opti.solve()
        value, stats = float(sol.value(cost)), sol.stats()
    except RuntimeError:  # Opti raises when IPOPT fails; report its status
        stats = opti.stats()
        try:
            value = float(opti.debug.value(cost))
        except RuntimeError:
            value = float("nan")
    return time.perf_counter() - t_start, value, int(stats["iter_count"]), stats["return_status"]


def bench_paper(rep: Report) -> None:
    """The paper example: direct (penalty, hard), the three indirect methods, stage 2."""
    rep.data["paper"] = {}
    for constrained in (False, True):
        var = "constrained" if constrained else "unconstrained"
        d: dict = {}
        prob = examples.paper_problem(constrained)
        direct, total = _bench_direct(rep, var, prob, d)
        _bench_indirect(rep, var, prob, constrained, direct.cost, d)
        lb = d["indirect_lbfgs"]["to_0.1%"]["seconds"]
        if lb is not None:
            d["lbfgs_over_direct"] = lb / total
            rep.row(f"{var}: lbfgs (to 0.1%) / direct (total)", f"{lb / total:7.2f}x")
        if not rep.quick:
            _bench_stage2(rep, var, prob, d)
        rep.data["paper"][var] = d


def _bench_direct(rep: Report, var: str, prob, d: dict) -> tuple[Any, float]:
    """solve_direct on ``prob``: penalty (built, then again on the built NLP) and, unless quick,
    hard constraints; the rows reported and the numbers put in ``d``.

    Returns:
        ``(the penalty Solution, its total seconds)``.
    """
    row = rep.row
    direct, total = timed(solve_direct, prob)
    d["direct_penalty"] = {
        "total": total,
        "build": direct.build_time,
        "solve": direct.solve_time,
        "iterations": direct.iterations,
        "cost": direct.cost,
        "status": direct.status,
    }
    row(
        f"{var}: solve_direct penalty",
        f"{total:7.3f} s total ({direct.build_time:.3f} build), "
        f"{direct.iterations} it, Q* = {direct.cost:.6f}",
    )
    _, again = timed(solve_direct, prob)
    d["direct_penalty"]["resolve"] = again
    row(f"{var}: solve_direct penalty, built", f"{again:7.3f} s")
    if not rep.quick:
        hard, t_hard = timed(solve_direct, prob, constraints="hard")
        d["direct_hard"] = {
            "total": t_hard,
            "iterations": hard.iterations,
            "cost": hard.cost,
            "status": hard.status,
            "max_violation": hard.max_violation,
        }
        row(
            f"{var}: solve_direct hard",
            f"{t_hard:7.3f} s, {hard.iterations} it, Q* = {hard.cost:.6f}, {hard.status}",
        )
    return direct, total


def _bench_indirect(rep: Report, var: str, prob, constrained: bool, direct_cost: float, d: dict) -> None:
    """The three indirect methods on ``prob`` (50 iterations of paper and armijo when quick), each
    with the iterations and seconds to 1 % and 0.1 % above the direct solve's ``direct_cost``."""
    runs: tuple[tuple[str, dict[str, Any]], ...] = (
        ("paper", {"gain": 1e-5} if constrained else {}),
        ("armijo", {}),
        ("lbfgs", {}),
    )
    for method, kw in runs:
        if rep.quick and method != "lbfgs":
            kw = kw | {"max_iter": 50}
        stamps: list[float] = []
        t0 = time.perf_counter()
        sol = solve_indirect(
            prob, method, callback=lambda *a, t0=t0, st=stamps: st.append(time.perf_counter() - t0), **kw
        )
        entry = {
            "iterations": sol.iterations,
            "time": sol.solve_time,
            "cost": sol.cost,
            "status": sol.status,
        }
        for pct, tgt in (("1%", 1.01), ("0.1%", 1.001)):
            it, sec = time_to(sol, tgt * direct_cost, stamps)
            entry[f"to_{pct}"] = {"iterations": it, "seconds": sec}
        d[f"indirect_{method}"] = entry
        fmt = lambda e: "never" if e["iterations"] is None else f"{e['iterations']} it / {e['seconds']:.3f} s"
        rep.row(
            f"{var}: indirect {method}",
            f"{sol.solve_time:7.3f} s, {sol.iterations} it, {sol.status}; "
            f"to 1%: {fmt(entry['to_1%'])}; to 0.1%: {fmt(entry['to_0.1%'])}",
        )


def _bench_stage2(rep: Report, var: str, prob, d: dict) -> None:
    """Stage 2 on ``prob``: a 72-point grid and 48 evaluations of the EP search."""
    for method, budget in (("grid", 72), ("ep", 48)):
        count = {"grid": "grid_points", "ep": "evaluations"}[method]
        res, t_s = timed(search_initial_pose, prob, method, **{count: budget}, rng=0, progress=False)
        d[f"stage2_{method}"] = {
            "time": t_s,
            "solves": res.n_computed,
            "best_cost": res.best.cost,
            "best_alpha": res.alpha.tolist(),
            "best_branch": res.branch,
        }
        rep.row(
            f"{var}: stage 2 {method}",
            f"{t_s:7.2f} s, {res.n_computed} solves, Q* = {res.best.cost:.6f}",
        )


def bench_peer(rep: Report) -> None:
    """The hand-written CasADi Opti peer on the constrained paper example (skipped when quick)."""
    if rep.quick:
        return
    t_peer, c_peer, it_peer, st_peer = opti_peer(examples.paper_problem(True))
    ours = rep.data["paper"]["constrained"]["direct_penalty"]["total"]
    rep.data["peer"] = {
        "time": t_peer,
        "cost": c_peer,
        "iterations": it_peer,
        "status": st_peer,
        "ratio": t_peer / ours,
    }
    rep.row(
        "peer: hand-written Opti (constrained)",
        f"{t_peer:7.3f} s, {it_peer} it, Q* = {c_peer:.6f}, {st_peer}; redres is {t_peer / ours:.1f}x faster",
    )
