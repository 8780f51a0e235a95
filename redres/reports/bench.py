"""``redres bench``: solve times, iterations, scaling and a hand-written CasADi peer.

Timings are wall-clock seconds on this machine, measured once per entry in one process (the
first solve of a problem includes its model and NLP build; ``build`` says how much of it).
Every section runs on CasADi's interpreted derivatives (``REDRES_COMPILED=0``, what a first
run on a cold kernel cache sees) except :data:`COMPILED_SECTIONS`, which time the compiled
kernels of :mod:`redres.kernel_cache` beside them.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import casadi as ca
import numpy as np

from .. import examples
from .._io import write_json
from ..drivers.convergence import convergence_study
from ..drivers.stage2.manifold import SelfMotionManifold
from ..drivers.stage2.multistart import MULTISTART_MAX_ITER
from ..drivers.stage2.search import search_initial_pose
from ..exceptions import PoseError
from ..solvers import kernel_cache
from ..solvers.direct import build_direct, solve_direct
from ..solvers.indirect import solve_indirect
from ..solvers.kernel_cache import compile_kernels

__all__ = ["SECTIONS", "opti_peer", "run_bench"]


def _timed(fn, *a, **k):
    t = time.perf_counter()
    out = fn(*a, **k)
    return out, time.perf_counter() - t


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
    ge = ca.sum1(ca.DM(pb.phi) * ca.fmax(ca.vertcat(*r), 0) ** 2)
    vlo, vhi = pb.velocity_limits
    L = (
        0.5 * ca.dot(g, g)
        + pb.k_h / ca.sqrt(ca.det(J @ J.T))
        + 0.5 * ca.sum1(ca.DM(pb.K_t) * ca.fmax(ca.vertcat(g - vhi, vlo - g), 0) ** 2)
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
    cost = 0
    for k in range(N):
        nxt = F(ca.vertcat(S[:, k], 0), U[:, k], pb.t[k])
        opti.subject_to(S[:, k + 1] == nxt[: n + 1])
        cost += nxt[n + 1]
    d = S[:n, N] - S[:n, 0]
    cost += 0.5 * ca.dot(d, ca.DM(pb.K_f) * d) + 0.5 * pb.k_f * S[n, N] ** 2
    theta0 = pb.start_pose()
    opti.subject_to(S[:n, 0] == theta0)
    opti.set_initial(S[:n, :], np.tile(theta0[:, None], (1, N + 1)))  # θ = 0 is singular
    opti.subject_to(S[n, 0] == 0)
    opti.minimize(cost)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes"} | dict(ipopt_options or {}))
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


def _time_to(sol, target: float, stamps: list[float]):
    """Iterations and seconds until the history first reaches ``target``."""
    h = sol.history["cost"]
    hit = np.flatnonzero(h <= target)
    if hit.size == 0:
        return None, None
    i = int(hit[0])
    return i, (stamps[i - 1] if i > 0 else 0.0)


class _Report:
    """The rows printed so far and the JSON data of a benchmark run."""

    def __init__(self, quick: bool):
        self.quick = quick
        self.rows: list[tuple[str, str]] = []
        self.data: dict = {"quick": quick}

    def row(self, name: str, text: str) -> None:
        self.rows.append((name, text))
        print(f"{name:<43} {text}", flush=True)


def bench_paper(rep: _Report) -> None:
    """The paper example: direct (penalty, hard), the three indirect methods, stage 2."""
    quick, row = rep.quick, rep.row
    rep.data["paper"] = {}
    for constrained in (False, True):
        var = "constrained" if constrained else "unconstrained"
        d: dict = {}
        prob = examples.paper_problem(constrained)
        direct, total = _timed(solve_direct, prob)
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
        _, again = _timed(solve_direct, prob)
        d["direct_penalty"]["resolve"] = again
        row(f"{var}: solve_direct penalty, built", f"{again:7.3f} s")
        if not quick:
            hard, t_hard = _timed(solve_direct, prob, constraints="hard")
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
        for method, kw in (("paper", {"gain": 1e-5} if constrained else {}), ("armijo", {}), ("lbfgs", {})):
            if quick and method != "lbfgs":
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
                it, sec = _time_to(sol, tgt * direct.cost, stamps)
                entry[f"to_{pct}"] = {"iterations": it, "seconds": sec}
            d[f"indirect_{method}"] = entry
            fmt = lambda e: (
                "never" if e["iterations"] is None else f"{e['iterations']} it / {e['seconds']:.3f} s"
            )
            row(
                f"{var}: indirect {method}",
                f"{sol.solve_time:7.3f} s, {sol.iterations} it, {sol.status}; "
                f"to 1%: {fmt(entry['to_1%'])}; to 0.1%: {fmt(entry['to_0.1%'])}",
            )
        lb = d["indirect_lbfgs"]["to_0.1%"]["seconds"]
        if lb is not None:
            d["lbfgs_over_direct"] = lb / total
            row(f"{var}: lbfgs (to 0.1%) / direct (total)", f"{lb / total:7.2f}x")
        if not quick:
            for method, budget in (("grid", 72), ("ep", 48)):
                count = {"grid": "grid_points", "ep": "evaluations"}[method]
                res, t_s = _timed(search_initial_pose, prob, method, **{count: budget}, rng=0, progress=False)
                d[f"stage2_{method}"] = {
                    "time": t_s,
                    "solves": res.n_computed,
                    "best_cost": res.best.cost,
                    "best_alpha": res.alpha.tolist(),
                    "best_branch": res.branch,
                }
                row(
                    f"{var}: stage 2 {method}",
                    f"{t_s:7.2f} s, {res.n_computed} solves, Q* = {res.best.cost:.6f}",
                )
        rep.data["paper"][var] = d


def bench_peer(rep: _Report) -> None:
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


def bench_scaling_N(rep: _Report) -> None:
    """One constrained paper solve (build included) against the number of intervals N."""
    Ns = (50, 100, 200) if rep.quick else (50, 100, 200, 400, 800)
    rep.data["scaling_N"] = []
    for N in Ns:
        sol, t = _timed(solve_direct, examples.paper_problem(True, N=N))
        rep.data["scaling_N"].append({"N": N, "time": t, "iterations": sol.iterations, "cost": sol.cost})
        rep.row(f"scaling: solve_direct constrained, N = {N}", f"{t:7.3f} s, {sol.iterations} it")
    ts = np.array([e["time"] for e in rep.data["scaling_N"]])
    slope = float(np.polyfit(np.log(Ns), np.log(ts), 1)[0])
    rep.data["scaling_N_exponent"] = slope
    rep.row("scaling: fitted exponent of time ~ N^p", f"{slope:7.2f}")


def bench_scaling_n(rep: _Report) -> None:
    """Planar arms of n links: direct and L-BFGS, build included."""
    rep.data["scaling_n"] = []
    for n in (3, 5) if rep.quick else (3, 5, 10, 20):
        p = examples.planar_problem(n)
        d_sol, t_d = _timed(solve_direct, p)
        l_sol, t_l = _timed(solve_indirect, p, "lbfgs")
        rep.data["scaling_n"].append(
            {"n": n, "direct": t_d, "lbfgs": t_l, "cost_direct": d_sol.cost, "cost_lbfgs": l_sol.cost}
        )
        rep.row(
            f"scaling: planar arm n = {n}", f"direct {t_d:7.3f} s, lbfgs {t_l:7.3f} s, Q* = {d_sol.cost:.5f}"
        )


def bench_panda(rep: _Report) -> None:
    """The Franka Panda (n = 7, m = 3): direct and L-BFGS, build included."""
    pp = examples.panda_problem(True, N=25 if rep.quick else 50)
    pd, t_pd = _timed(solve_direct, pp)
    pl, t_pl = _timed(solve_indirect, pp, "lbfgs")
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


#: The problems of :func:`bench_speed` (issue 15's targets), by name.
SPEED_PROBLEMS = {
    "paper_problem(True)": lambda: examples.paper_problem(True),
    "panda_problem()": lambda: examples.panda_problem(),
    "panda_pose_problem()": lambda: examples.panda_pose_problem(),
    "planar_problem(20)": lambda: examples.planar_problem(20),
}


def speed_run(name: str) -> dict:
    """One cold-to-warm run of a :data:`SPEED_PROBLEMS` problem (meant for a fresh process).

    The direct method with its defaults, in this process's ``$REDRES_COMPILED`` mode. Seconds:
    ``model`` (building the Model), ``nlp`` (the NLP on it), ``first_solve`` (the cold solve after
    them), ``warm_solve`` (a second solve on the built NLP); ``kernels`` is the solver's name
    (``redres_direct_kernels`` with compiled kernels); ``peak_rss_mb`` this process's peak memory.
    In ``auto`` mode without a cached entry it returns before solving.
    """

    problem = SPEED_PROBLEMS[name]()
    _, t_model = _timed(lambda: problem.model)
    nlp, t_nlp = _timed(build_direct, problem)
    out = {"problem": name, "model": t_model, "nlp": t_nlp, "build": t_model + t_nlp}
    out["kernels"] = nlp.nlpsol.name()
    if nlp.nlpsol.name() == "redres_direct" and os.environ.get("REDRES_COMPILED", "auto") == "auto":
        return out
    if out["kernels"] == "redres_direct_kernels":  # what compiling the entry took, once
        meta = json.loads(kernel_cache.entry_path(problem).read_text())
        out["compile_s"], out["compile_cpu_s"] = float(meta["compile_s"]), float(meta["compile_cpu_s"])
    first, t_first = _timed(solve_direct, problem)
    _, t_warm = _timed(solve_direct, problem)
    return out | {
        "first_solve": t_first,
        "cold_total": t_model + t_nlp + t_first,
        "warm_solve": t_warm,
        "iterations": first.iterations,
        "cost": first.cost,
        "status": first.status,
        "peak_rss_mb": _peak_rss_mb(),
    }


def _peak_rss_mb() -> float:
    """This process's peak resident memory [MB]: VmHWM, which starts afresh at exec (getrusage's
    ru_maxrss keeps the forking parent's, 530 MB in a full bench run), else ru_maxrss."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _speed_child(name: str, mode: str) -> dict | str:
    """:func:`speed_run` in a fresh Python process with ``$REDRES_COMPILED`` = ``mode``; or its error."""
    code = f"import json; from redres.reports.bench import speed_run; print(json.dumps(speed_run({name!r})))"
    env = os.environ | {"REDRES_COMPILED": mode}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    if done.returncode != 0:
        return (done.stderr.strip().splitlines() or ["no output"])[-1]
    return json.loads(done.stdout.strip().splitlines()[-1])


def bench_speed(rep: _Report) -> None:
    """Issue 15's targets: build, cold and warm solves, compiled kernels and memory, per problem.

    Every run is a fresh Python process (a cold start, nothing built before): the interpreted
    path (``REDRES_COMPILED=0``), then the compiled one on a warm cache (the kernels are
    compiled first when they are not cached, :func:`~redres.compile_kernels`; the row gives
    what that took, once). Medians of 3 runs; ``--quick``: the paper example, one run.
    """

    names = ["paper_problem(True)"] if rep.quick else list(SPEED_PROBLEMS)
    rep.data["speed"] = {}
    for name in names:
        repeats = 1 if rep.quick else 3
        entry: dict = {}
        for mode, label in (("0", "interpreted"), ("auto", "compiled")):
            if label == "compiled":
                compile_kernels(SPEED_PROBLEMS[name]())
            runs: list[dict] = []
            for _ in range(repeats):
                run = _speed_child(name, mode)
                if isinstance(run, str):
                    rep.row(f"speed: {name}, {label}", f"failed: {run}")
                    break
                if "first_solve" not in run:  # auto mode found no cached kernels
                    break
                runs.append(run)
            if not runs:
                if label == "compiled":
                    rep.row(f"speed: {name}, compiled", "no kernels (no C compiler, or too large to compile)")
                continue
            keys = [k for k, v in runs[0].items() if isinstance(v, float)]
            med = {k: float(np.median([r[k] for r in runs])) for k in keys}
            entry[label] = runs[0] | med | {"runs": runs}
            rep.row(
                f"speed: {name}, {label}",
                f"build {med['build']:6.2f} s, first solve {med['first_solve']:6.3f} s "
                f"(cold {med['cold_total']:6.2f} s), warm {med['warm_solve']:6.3f} s, "
                f"{runs[0]['iterations']} it, Q* = {runs[0]['cost']:.10g}, {med['peak_rss_mb']:5.0f} MB "
                f"(median of {len(runs)})"
                + (f"; compiled once in {med['compile_s']:.1f} s" if "compile_s" in med else ""),
            )
        rep.data["speed"][name] = entry


def bench_convergence(rep: _Report) -> None:
    """Q*(N) for both paper examples, the Richardson limit, the error at the default N, and the
    time to reach 1e-4 relative error of the limit, beside the hand-written Opti peer's.

    The peer (:func:`opti_peer`, its controls constant per interval and projected at every RK4
    stage) starts from the same projected θ₀; it is run on the coarsest grids only, from the
    coarsest up, until it is within 1e-4 of the limit.
    """
    Ns = (50, 100, 200) if rep.quick else (50, 100, 200, 400, 800)
    rep.data["convergence"] = {}
    for constrained in (False, True):
        var = "constrained" if constrained else "unconstrained"
        study = convergence_study(examples.paper_problem(constrained), Ns)
        hit = study.first_within(1e-4) if np.isfinite(study.limit) else None  # no limit: study.reason
        entry = {
            "N": list(study.N),
            "cost": list(study.cost),
            "iterations": list(study.iterations),
            "seconds": list(study.seconds),
            "limit": study.limit,
            "order": study.order,
            "reason": study.reason,
            "error_at_N100": float(study.relative_error[list(study.N).index(100)]),
            "to_1e-4": None if hit is None else {"N": hit[0], "seconds": hit[1]},
        }
        rep.row(
            f"convergence {var}: Q*(N)",
            " ".join(f"{q:.7f}" for q in study.cost) + f" (N = {', '.join(map(str, study.N))})",
        )
        rep.row(
            f"convergence {var}: limit, order",
            f"{study.limit:.7f}, p = {study.order:.2f}; error at N = 100: {entry['error_at_N100']:.2e}",
        )
        if not rep.quick:
            peer = []
            for N in (25, 50, 100):
                t_peer, c_peer, it_peer, st_peer = opti_peer(examples.paper_problem(constrained, N=N))
                err = abs(c_peer - study.limit) / abs(study.limit)
                peer.append(
                    {"N": N, "seconds": t_peer, "cost": c_peer, "iterations": it_peer, "status": st_peer}
                    | {"error": err}
                )
                if err <= 1e-4:
                    break
            entry["peer"] = peer
            if hit is not None and peer[-1]["error"] <= 1e-4:
                entry["peer_over_redres_to_1e-4"] = peer[-1]["seconds"] / hit[1]
                rep.row(
                    f"convergence {var}: time to 1e-4",
                    f"redres {hit[1]:.3f} s (N = {hit[0]}), Opti peer {peer[-1]['seconds']:.2f} s "
                    f"(N = {peer[-1]['N']}): {entry['peer_over_redres_to_1e-4']:.1f}x",
                )
        elif hit is not None:
            rep.row(f"convergence {var}: time to 1e-4", f"redres {hit[1]:.3f} s (N = {hit[0]})")
        rep.data["convergence"][var] = entry


def _random_poses(manifold, count: int, seed: int) -> np.ndarray:
    """``count`` random feasible poses on Γ(x(t₀)): uniform joint angles projected, no spreading."""
    pb, rng, out = manifold.problem, np.random.default_rng(seed), []
    lo, hi = (np.maximum(pb.joint_limits[0], -np.pi), np.minimum(pb.joint_limits[1], np.pi))
    while len(out) < count:
        try:
            th = manifold.project(rng.uniform(lo, hi))
        except PoseError:
            continue
        if manifold.feasible(th):
            out.append(th)
    return np.array(out)


def bench_stage2(rep: _Report) -> None:
    """Issue 15.2: stage 2 on the 7-dof arms, two threads, kernels compiled first (its own row).

    panda_pose_problem() (n − m = 1, 8 components): the sweep, from the problem's pose and from
    a feasible pose on another component. panda_problem() (n − m = 4): the multistart (24 poses
    spread over Γ, each a free-initial-pose solve) against random restarts (random poses on Γ:
    stage-1 solves from them, and free-pose solves from them) and CMA-ES on the local chart.
    Skipped when quick.
    """
    if rep.quick:
        return
    rep.data["stage2"] = {}
    pose = examples.panda_pose_problem()
    _, t_compile = _timed(compile_kernels, pose)
    manifold, t_manifold = _timed(SelfMotionManifold, pose)
    home = manifold.coordinates(pose.theta0)[1]
    other = next(
        th for a, b in manifold.grid(16) if b != home and manifold.feasible(th := manifold.theta(a, b))
    )
    entry = {"compile_s": t_compile, "manifold_s": t_manifold}
    for label, theta0 in (("own pose", pose.theta0), ("another component", other)):
        with ThreadPoolExecutor(2) as ex:
            res, t = _timed(
                search_initial_pose, pose.replace(theta0=theta0), "sweep", executor=ex, progress=False
            )
        solves = sum(e.iterations > 0 for e in res.evaluations)
        entry[label] = {
            "seconds": t,
            "cost": float(res.best.cost),
            "solves": solves,
            "success": res.best.success,
        }
        rep.row(
            f"stage 2 panda_pose_problem(): sweep from {label}",
            f"{t:6.1f} s, {solves} solves + refinement, Q* = {res.best.cost:.6f} (before it: "
            f"compile_kernels {t_compile:.1f} s, a check when cached; the manifold's components traced "
            f"in {t_manifold:.1f} s)",
        )
    rep.data["stage2"]["panda_pose_problem()"] = entry

    arm = examples.panda_problem()
    _, t_compile = _timed(compile_kernels, arm)
    manifold = SelfMotionManifold(arm)
    entry = {"compile_s": t_compile}
    with ThreadPoolExecutor(2) as ex:
        ms, t = _timed(search_initial_pose, arm, "multistart", starts=24, executor=ex, progress=False)
        entry["multistart"] = {"seconds": t, "cost": float(ms.best.cost), "solves": 24}
        rep.row(
            "stage 2 panda_problem(): multistart",
            f"{t:6.1f} s, 24 spread starts (free-pose solves), Q* = {ms.best.cost:.6f}",
        )
        cma, t = _timed(search_initial_pose, arm, "cma", evaluations=48, executor=ex, progress=False)
        entry["cma chart"] = {"seconds": t, "cost": float(cma.best.cost), "solves": 48}
        rep.row(
            "stage 2 panda_problem(): CMA-ES on the chart", f"{t:6.1f} s, 48 solves, Q* = {cma.best.cost:.6f}"
        )
        for refine in (False, True):
            bests, t_all = [], 0.0
            for seed in range(3):
                starts = _random_poses(manifold, 24, seed)
                if refine:
                    run = lambda th: (
                        solve_direct(
                            arm, theta0=th, free_initial_pose=True, max_iter=MULTISTART_MAX_ITER
                        ).cost
                    )
                else:
                    run = lambda th: solve_direct(arm, theta0=th).cost
                costs, t = _timed(lambda f=run, s=starts: list(ex.map(f, s)))
                bests.append(min(costs))
                t_all += t
            label = "random restarts" + (" + free-pose solves" if refine else " (stage-1 solves)")
            entry[label] = {"seconds_per_run": t_all / 3, "best_costs": bests, "solves": 24}
            rep.row(
                f"stage 2 panda_problem(): {label}",
                f"24 random poses on Γ, 3 seeds: best Q* = {', '.join(f'{c:.6f}' for c in bests)} "
                f"({t_all / 3:.1f} s per run)",
            )
    rep.data["stage2"]["panda_problem()"] = entry


#: The sections of ``redres bench``, in the order they run.
SECTIONS = (
    bench_paper,
    bench_peer,
    bench_convergence,
    bench_scaling_N,
    bench_scaling_n,
    bench_panda,
    bench_speed,
    bench_stage2,
)
#: The sections that time the compiled kernels; the others run interpreted (REDRES_COMPILED=0).
COMPILED_SECTIONS = (bench_speed, bench_stage2)


def run_bench(out: Path, quick: bool = False) -> dict:
    """Run every section of :data:`SECTIONS`, print a table and write JSON to ``out``."""
    rep = _Report(quick)
    for section in SECTIONS:
        if section in COMPILED_SECTIONS:
            section(rep)
            continue
        saved = os.environ.get("REDRES_COMPILED")
        os.environ["REDRES_COMPILED"] = "0"  # what a first run on a cold kernel cache sees
        try:
            section(rep)
        finally:
            if saved is None:
                del os.environ["REDRES_COMPILED"]
            else:
                os.environ["REDRES_COMPILED"] = saved
    rep.data["peak_rss_mb"] = _peak_rss_mb()
    rep.row("peak memory (max RSS)", f"{rep.data['peak_rss_mb']:7.1f} MB")
    write_json(out, rep.data)
    print(f"\nwrote {out}")
    return rep.data
