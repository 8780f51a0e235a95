"""Figures and animations of solutions (the only module that imports matplotlib).

Every function returns the :class:`matplotlib.figure.Figure` it drew on (or the animation),
so that notebooks show it and scripts can ``fig.savefig(...)`` it.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation
from matplotlib.figure import Figure

from .solution import Solution

__all__ = [
    "animate",
    "plot_arm",
    "plot_convergence",
    "plot_joint_angles",
    "plot_joint_rates",
    "plot_landscape",
    "plot_overlay",
    "plot_solution",
]

_LIMIT_STYLE = dict(color="tab:red", alpha=0.22, lw=0)


def _axes(ax, n_rows=1, figsize=(7, 4)):
    if ax is not None:
        return ax.figure, ax
    fig, ax = plt.subplots(n_rows, 1, figsize=figsize, constrained_layout=True)
    return fig, ax


def _problem(sol: Solution):
    if sol.problem is None:
        raise ValueError("this Solution has no problem attached; load it with Solution.load(path, problem)")
    return sol.problem


def _bands(ax, lo, hi, t):
    span = hi - lo
    ax.fill_between(t, hi, hi + 0.15 * span + 0.2, **_LIMIT_STYLE)
    ax.fill_between(t, lo - 0.15 * span - 0.2, lo, **_LIMIT_STYLE)
    for v in (lo, hi):
        ax.axhline(v, color="tab:red", lw=0.8, ls="--")


def plot_joint_angles(sol: Solution, ax=None, label: str | None = None) -> Figure:
    """Joint angles θ_i(t) [rad] against time, with the joint-limit bands shaded.

    Args:
        sol: The solution.
        ax: One axes per joint (a sequence), or None for a new figure.
        label: Legend label.
    """
    pb = _problem(sol)
    if ax is None:
        fig, axs = plt.subplots(pb.n, 1, figsize=(7, 1.6 * pb.n + 0.6), sharex=True, constrained_layout=True)
    else:
        axs = np.atleast_1d(ax)
        fig = axs[0].figure
    axs = np.atleast_1d(axs)
    for i, a in enumerate(axs[: pb.n]):
        a.plot(sol.t, sol.theta[:, i], label=label or sol.solver)
        if pb.joint_limits is not None:
            _bands(a, pb.joint_limits[0][i], pb.joint_limits[1][i], sol.t)
            a.set_ylim(pb.joint_limits[0][i] - 0.3, pb.joint_limits[1][i] + 0.3)
        a.set_ylabel(f"θ{i + 1} [rad]")
        a.grid(alpha=0.3)
    axs[min(pb.n, len(axs)) - 1].set_xlabel("t [s]")
    axs[0].set_title("joint angles (shaded: beyond the joint limits)")
    return fig


def plot_joint_rates(sol: Solution, ax=None, label: str | None = None) -> Figure:
    """Joint rates θ̇_i(t) [rad/s] against time, with the velocity-limit bands shaded."""
    pb = _problem(sol)
    fig, ax = _axes(ax)
    td = sol.theta_dot
    for i in range(pb.n):
        ax.step(sol.t, td[:, i], where="post", label=f"θ̇{i + 1}" + (f" ({label})" if label else ""))
    if pb.velocity_limits is not None:
        lo, hi = pb.velocity_limits
        for b_lo, b_hi in {(float(a), float(b)) for a, b in zip(lo, hi, strict=True)}:
            _bands(ax, b_lo, b_hi, sol.t)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint rate [rad/s]")
    ax.set_title("joint rates (shaded: beyond the velocity limits)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize="small", ncol=pb.n)
    return fig


def _chain(pb, theta) -> np.ndarray:
    """Positions of the robot's points in chain order, shape (n_points, dim)."""
    return np.array(list(pb.robot.points(theta).values()))


def _on(ob) -> str:
    return getattr(ob, "point", None) or "-".join(getattr(ob, "points", ()))


def _draw_scene(ax, pb, t_path):
    x = pb.task.position(t_path)
    three_d = pb.robot.dim == 3
    ax.plot(*x.T[: 3 if three_d else 2], "k--", lw=1.2, label="task path")
    for ob in pb.obstacles:
        label = f"obstacle {ob.name} (on {_on(ob)})"
        if three_d:
            u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
            c, r = ob.center, ob.radius
            ax.plot_wireframe(
                c[0] + r * np.cos(u) * np.sin(v),
                c[1] + r * np.sin(u) * np.sin(v),
                c[2] + r * np.cos(v),
                color="tab:gray",
                alpha=0.4,
                lw=0.6,
                label=label,
            )
        else:
            ax.add_patch(plt.Circle(ob.center[:2], ob.radius, color="tab:gray", alpha=0.45, label=label))
    ax.set_aspect("equal")
    ax.set_xlabel("x [length units]")
    ax.set_ylabel("y [length units]")
    if three_d:
        ax.set_zlabel("z [length units]")
    ax.grid(alpha=0.3)


def plot_arm(sol: Solution, frames: int = 12, ax=None, title: str | None = None) -> Figure:
    """The arm drawn at ``frames`` regular instants over the task path, with the obstacles.

    This is the paper's Fig. 1 (without inequality constraints) and Fig. 2 (with them) in one
    call. Planar robots are drawn in the plane, spatial ones (dim 3) in 3-D axes.
    """
    pb = _problem(sol)
    three_d = pb.robot.dim == 3
    if ax is None:
        fig = plt.figure(figsize=(6.5, 6), constrained_layout=True)
        ax = fig.add_subplot(projection="3d" if three_d else None)
    fig = ax.figure
    _draw_scene(ax, pb, np.linspace(pb.t0, pb.tf, 200))
    idx = np.linspace(0, sol.t.size - 1, frames).round().astype(int)
    colors = plt.cm.viridis(np.linspace(0, 1, frames))
    dims = 3 if three_d else 2
    for c, k in zip(colors, idx, strict=True):
        p = _chain(pb, sol.theta[k])
        ax.plot(*p.T[:dims], "-o", color=c, lw=2, ms=3, alpha=0.85)
    sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(sol.t[0], sol.t[-1]))
    fig.colorbar(sm, ax=ax, label="t [s]", shrink=0.8)
    ax.plot(*_chain(pb, sol.theta[0])[0, :dims].reshape(dims, 1), "ks", ms=8, label="base")
    ax.legend(loc="lower left", fontsize="small")
    ax.set_title(title or f"{sol.solver}: Q* = {sol.cost:.4g}")
    return fig


def animate(sol: Solution, interval: int = 40, trail: bool = True):
    """An animation of the arm along its motion (``matplotlib.animation.FuncAnimation``).

    In a notebook show it with ``IPython.display.HTML(anim.to_jshtml())``; save it with
    ``anim.save("arm.gif", writer="pillow")`` (or ``"ffmpeg"`` for MP4 where installed).
    """
    pb = _problem(sol)
    fig, ax = plt.subplots(figsize=(5.5, 5.5), constrained_layout=True)
    _draw_scene(ax, pb, np.linspace(pb.t0, pb.tf, 200))
    chain = np.array([_chain(pb, th) for th in sol.theta])
    lo, hi = chain.reshape(-1, chain.shape[-1]).min(0), chain.reshape(-1, chain.shape[-1]).max(0)
    ax.set_xlim(lo[0] - 0.5, hi[0] + 0.5)
    ax.set_ylim(lo[1] - 0.5, hi[1] + 0.5)
    (arm,) = ax.plot([], [], "-o", color="tab:blue", lw=3, ms=5)
    (path,) = ax.plot([], [], "-", color="tab:orange", lw=1.5)
    label = ax.text(0.02, 0.95, "", transform=ax.transAxes)
    plt.close(fig)

    def draw(k):
        arm.set_data(chain[k, :, 0], chain[k, :, 1])
        if trail:
            path.set_data(chain[: k + 1, -1, 0], chain[: k + 1, -1, 1])
        label.set_text(f"t = {sol.t[k]:.2f} s")
        return arm, path, label

    return animation.FuncAnimation(fig, draw, frames=sol.t.size, interval=interval, blit=True)


def plot_convergence(
    *sols: Solution, labels: Sequence[str] | None = None, reference: float | None = None
) -> Figure:
    """Q* and T_c against iteration (log scales) for one or several iterative solutions.

    Args:
        *sols: Solutions with a ``history`` (the indirect methods).
        labels: Legend labels; default the solvers' names.
        reference: An optimal cost (e.g. the direct method's) to plot Q* − reference instead.
    """
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for s, lab in zip(sols, labels or [s.solver for s in sols], strict=True):
        if "cost" not in s.history:
            continue
        it = np.arange(len(s.history["cost"]))
        q = s.history["cost"] - (reference if reference is not None else 0.0)
        a1.plot(it + 1, np.maximum(q, 1e-16), label=lab)
        a2.plot(it + 1, s.history["T_c"], label=lab)
    a1.set(
        xscale="log",
        yscale="log",
        xlabel="iteration + 1",
        ylabel="Q* − Q*_direct" if reference is not None else "Q*",
        title="cost",
    )
    a2.set(xscale="log", yscale="log", xlabel="iteration + 1", ylabel="T_c (eq. 31)", title="stationarity")
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize="small")
    return fig


def plot_overlay(a: Solution, b: Solution, labels: Sequence[str] | None = None) -> Figure:
    """Joint angles of two solutions on the same axes, and their difference [rad]."""
    pb = _problem(a)
    la, lb = labels or (a.solver, b.solver)
    fig, axs = plt.subplots(
        pb.n + 1, 1, figsize=(7, 1.5 * (pb.n + 1) + 0.6), sharex=True, constrained_layout=True
    )
    for i in range(pb.n):
        axs[i].plot(a.t, a.theta[:, i], lw=2.5, alpha=0.6, label=la)
        axs[i].plot(b.t, b.theta[:, i], "--", color="k", lw=1, label=lb)
        axs[i].set_ylabel(f"θ{i + 1} [rad]")
        axs[i].grid(alpha=0.3)
    axs[0].legend(fontsize="small")
    axs[-1].semilogy(a.t, np.abs(a.theta - b.theta).max(axis=1) + 1e-17)
    axs[-1].set_ylabel("max |Δθ| [rad]")
    axs[-1].set_xlabel("t [s]")
    axs[-1].grid(alpha=0.3, which="both")
    return fig


def plot_solution(sol: Solution) -> Figure:
    """The arm snapshots, the joint angles and the joint rates of one solution in one figure."""
    pb = _problem(sol)
    fig = plt.figure(figsize=(13, 5.5), constrained_layout=True)
    gs = fig.add_gridspec(pb.n + 1, 2, width_ratios=[1.1, 1])
    plot_arm(sol, ax=fig.add_subplot(gs[:, 0]))
    axs = [fig.add_subplot(gs[i, 1]) for i in range(pb.n)]
    plot_joint_angles(sol, ax=np.array(axs))
    plot_joint_rates(sol, ax=fig.add_subplot(gs[pb.n, 1]))
    return fig


def plot_landscape(result, ax=None) -> Figure:
    """The stage-2 landscape Q*_min(α) over the self-motion manifold, feasible α marked.

    Args:
        result: A :class:`~redres.SearchResult` (one-dimensional α).
    """
    fig, ax = _axes(ax, figsize=(8, 4))
    ev = result.evaluations
    alpha = np.array([e.alpha for e in ev], dtype=float)
    cost = np.array([e.cost for e in ev], dtype=float)
    feas = np.array([e.feasible for e in ev], dtype=bool)
    branch = np.array([e.branch for e in ev])
    solved = np.isfinite(cost)
    for b in sorted(set(branch.tolist())):
        sel = (branch == b) & solved
        order = np.argsort(alpha[sel, 0])
        ax.plot(alpha[sel, 0][order], cost[sel][order], "-", lw=1, label=f"branch {b:+d}")
        ax.plot(alpha[sel & feas, 0], cost[sel & feas], "o", ms=4, color="tab:green")
        ax.plot(alpha[sel & ~feas, 0], cost[sel & ~feas], "x", ms=5, color="tab:red")
    # starts that were not solved (unreachable or infeasible): a rug along the bottom
    rug = ~solved
    ax.plot(
        alpha[rug, 0],
        np.full(rug.sum(), 0.03),
        "|",
        ms=10,
        color="tab:red",
        transform=ax.get_xaxis_transform(),
    )
    ax.plot([], [], "o", color="tab:green", label="start pose within limits, clear of obstacles")
    ax.plot([], [], "x", color="tab:red", label="start pose violates a constraint")
    ax.plot([], [], "|", ms=10, color="tab:red", label="not solved (unreachable or infeasible start)")
    ax.plot(result.alpha[0], result.best.cost, "*", ms=16, color="gold", mec="k", label="best")
    ax.set_yscale("log")
    ax.set_xlabel("α: absolute angle of the last link at t₀ [rad]")
    ax.set_ylabel("Q*_min(α)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize="small")
    ax.set_title(f"stage 2 landscape ({result.method}, {len(ev)} evaluations)")
    return fig
