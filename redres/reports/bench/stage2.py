"""``redres bench`` section ``stage2``: stage 2 on the 7-dof arms, two threads, kernels compiled first."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ... import examples
from ...drivers.stage2.manifold import SelfMotionManifold
from ...drivers.stage2.methods.multistart import MULTISTART_MAX_ITER
from ...drivers.stage2.search import search_initial_pose
from ...exceptions import PoseError
from ...solvers.direct import solve_direct
from ...solvers.kernels import compile_kernels
from .common import Report, timed

__all__ = ["bench_stage2", "random_poses"]


def random_poses(manifold, count: int, seed: int) -> np.ndarray:
    """``count`` random feasible poses on Γ(x(t₀)): uniform joint angles projected, no spreading."""
    pb, rng = manifold.problem, np.random.default_rng(seed)
    out: list[np.ndarray] = []
    lo, hi = (np.maximum(pb.joint_limits[0], -np.pi), np.minimum(pb.joint_limits[1], np.pi))
    while len(out) < count:
        try:
            th = manifold.project(rng.uniform(lo, hi))
        except PoseError:
            continue
        if manifold.feasible(th):
            out.append(th)
    return np.array(out)


def bench_stage2(rep: Report) -> None:
    """Stage 2 on the 7-dof arms, two threads, kernels compiled first (its own row).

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
    _, t_compile = timed(compile_kernels, pose)
    manifold, t_manifold = timed(SelfMotionManifold, pose)
    home = manifold.coordinates(pose.theta0)[1]
    other = next(
        th for a, b in manifold.grid(16) if b != home and manifold.feasible(th := manifold.theta(a, b))
    )
    entry = {"compile_s": t_compile, "manifold_s": t_manifold}
    for label, theta0 in (("own pose", pose.theta0), ("another component", other)):
        with ThreadPoolExecutor(2) as ex:
            res, t = timed(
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
    _, t_compile = timed(compile_kernels, arm)
    manifold = SelfMotionManifold(arm)
    entry = {"compile_s": t_compile}
    with ThreadPoolExecutor(2) as ex:
        ms, t = timed(search_initial_pose, arm, "multistart", starts=24, executor=ex, progress=False)
        entry["multistart"] = {"seconds": t, "cost": float(ms.best.cost), "solves": 24}
        rep.row(
            "stage 2 panda_problem(): multistart",
            f"{t:6.1f} s, 24 spread starts (free-pose solves), Q* = {ms.best.cost:.6f}",
        )
        cma, t = timed(search_initial_pose, arm, "cma", evaluations=48, executor=ex, progress=False)
        entry["cma chart"] = {"seconds": t, "cost": float(cma.best.cost), "solves": 48}
        rep.row(
            "stage 2 panda_problem(): CMA-ES on the chart", f"{t:6.1f} s, 48 solves, Q* = {cma.best.cost:.6f}"
        )
        for refine in (False, True):
            bests, t_all = [], 0.0
            for seed in range(3):
                starts = random_poses(manifold, 24, seed)
                if refine:
                    run = lambda th: (
                        solve_direct(
                            arm, theta0=th, free_initial_pose=True, max_iter=MULTISTART_MAX_ITER
                        ).cost
                    )
                else:
                    run = lambda th: solve_direct(arm, theta0=th).cost
                costs, t = timed(lambda f=run, s=starts: list(ex.map(f, s)))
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
