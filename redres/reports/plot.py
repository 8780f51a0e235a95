"""Figures and animations of solutions (the only module that imports matplotlib).

Every function returns the :class:`matplotlib.figure.Figure` it drew on (or the animation),
so that notebooks show it and scripts can ``fig.savefig(...)`` it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, cast

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

if TYPE_CHECKING:
    from mpl_toolkits.mplot3d.art3d import Line3D
    from mpl_toolkits.mplot3d.axes3d import Axes3D

from ..exceptions import InvalidOptionError
from ..model.world.drawing import Drawing, capsule_outline, capsule_wire
from ..results.solution import Solution
from ..results.trajectory import joint_units
from . import scene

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
_OBSTACLE_STYLE = dict(color="tab:gray", alpha=0.4)
_TABLE_COLOR = "tan"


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
    """Shade beyond ``lo`` and beyond ``hi``; an infinite side (no limit there) is not drawn."""
    width = 0.15 * (hi - lo) + 0.2 if np.isfinite(hi - lo) else 0.5
    if np.isfinite(hi):
        ax.fill_between(t, hi, hi + width, **_LIMIT_STYLE)
        ax.axhline(hi, color="tab:red", lw=0.8, ls="--")
    if np.isfinite(lo):
        ax.fill_between(t, lo - width, lo, **_LIMIT_STYLE)
        ax.axhline(lo, color="tab:red", lw=0.8, ls="--")


def plot_joint_angles(sol: Solution, ax=None, label: str | None = None) -> Figure:
    """Joint angles θ_i(t) [rad] against time, with the joint-limit bands shaded; each axis is
    labelled by the joint's name (:attr:`redres.Robot.joint_names`).

    A joint without a limit on a side (±inf) has no band there, and that side of its axis
    follows the data.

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
    units = joint_units(pb.robot, pb.n)
    for i, a in enumerate(axs[: pb.n]):
        a.plot(sol.t, sol.theta[:, i], label=label or sol.label)
        if pb.joint_limits is not None:
            lo, hi = float(pb.joint_limits[0][i]), float(pb.joint_limits[1][i])
            _bands(a, lo, hi, sol.t)
            a.set_ylim(
                (lo if np.isfinite(lo) else sol.theta[:, i].min()) - 0.3,
                (hi if np.isfinite(hi) else sol.theta[:, i].max()) + 0.3,
            )
        a.set_ylabel(f"{pb.robot.joint_names[i]} [{units[i]}]")
        a.grid(alpha=0.3)
    axs[min(pb.n, len(axs)) - 1].set_xlabel("t [s]")
    axs[0].set_title("joint angles (shaded: beyond the joint limits)")
    return fig


def plot_joint_rates(sol: Solution, ax=None, label: str | None = None) -> Figure:
    """Joint rates θ̇_i(t) [rad/s] against time, with the velocity-limit bands shaded.

    The rates are continuous (the controls are a first-order hold): they are drawn from the
    model integrated at eight samples per interval (:meth:`Solution.sample`), not from the nodes.
    """
    pb = _problem(sol)
    fig, ax = _axes(ax)
    traj = sol.sample(rate=8.0 / pb.h)
    for i in range(pb.n):
        ax.plot(traj.t, traj.qd[:, i], label=traj.joint_names[i] + (f" ({label})" if label else ""))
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


def _label(ob) -> str:
    return f"obstacle {ob.name} ({ob.acts_on})"


def _is_3d(ax) -> bool:
    return getattr(ax, "name", None) == "3d"


def _check_axes(ax, pb, what: str) -> None:
    if (pb.robot.dim == 3) != _is_3d(ax):
        need = "3-D axes (fig.add_subplot(projection='3d'))" if pb.robot.dim == 3 else "2-D axes"
        raise InvalidOptionError(f"{what} of a robot with dim {pb.robot.dim} needs {need}")


def _draw_ball(ax, c, r, label, gid, three_d) -> None:
    if three_d:
        u, v = np.mgrid[0 : 2 * np.pi : 24j, 0 : np.pi : 12j]
        x, y, z = c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v), c[2] + r * np.cos(v)
        ax.plot_wireframe(x, y, z, color="tab:gray", alpha=0.4, lw=0.6, label=label, gid=gid)
    else:
        ax.add_patch(plt.Circle(c[:2], r, color="tab:gray", alpha=0.45, label=label, gid=gid))


def _draw_bounded(ax, drawing: Drawing, label: str | None, three_d: bool) -> None:
    """A drawing's faces (filled), lines (a wireframe) and ball, whatever the shape; the legend
    entry on its first artist, every artist's ``gid`` the drawing's kind."""
    gid = drawing.kind
    if drawing.faces:
        if three_d:
            art = Poly3DCollection(
                list(drawing.faces), facecolor="tab:gray", edgecolor="k", alpha=0.3, lw=0.6
            )
            ax.add_collection3d(art)
            art.set(label=label, gid=gid)
        else:
            for k, face in enumerate(drawing.faces):
                ax.add_patch(
                    plt.Polygon(
                        face, closed=True, label=label if k == 0 else None, gid=gid, **_OBSTACLE_STYLE
                    )
                )
        label = None
    if drawing.lines:
        if three_d:
            art = Line3DCollection(list(drawing.lines), colors="tab:gray", lw=0.8)
            ax.add_collection3d(art)
        else:
            art = ax.add_collection(LineCollection(list(drawing.lines), colors="tab:gray", lw=0.8))
        art.set(label=label, gid=gid)
        label = None
    if drawing.ball is not None:
        _draw_ball(ax, np.asarray(drawing.ball[0], float), float(drawing.ball[1]), label, gid, three_d)


def _draw_scene(ax, pb, t_path) -> np.ndarray:
    """Draw the task path and the bounded obstacles; return the points they span, shape (k, dim).

    Every obstacle is drawn from its own :meth:`~redres.model.world.Obstacle.drawing` (an
    obstacle without one is refused, never guessed at). Spatial robots (dim 3) are drawn in 3-D
    axes; the caller draws the planes (:func:`_draw_planes`) and makes the 3-D aspect equal with
    :func:`_equal_3d` once the arm is drawn too.
    """
    x = pb.task.position(t_path)
    three_d = pb.robot.dim == 3
    dims = 3 if three_d else 2
    ax.plot(*x.T[:dims], "k--", lw=1.2, label="task path")
    span = [x[:, :dims]]
    for ob in pb.obstacles:
        drawing = ob.drawing(dims)
        bound = drawing.bounds
        if bound is None:  # a plane (drawn by _draw_planes), the self-collision pairs
            continue
        span.append(bound[:, :dims])
        _draw_bounded(ax, drawing, _label(ob), three_d)
    ax.set_xlabel("x [length units]")
    ax.set_ylabel("y [length units]")
    if three_d:
        ax.set_zlabel("z [length units]")
    else:
        ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    return np.vstack(span)


def _draw_planes(ax, pb, points: np.ndarray) -> list[np.ndarray]:
    """Draw each obstacle's plane under ``points`` (k, dim) (:func:`~redres.reports.scene.plane_patch`:
    a translucent patch in 3-D, a line in 2-D); return the patches' vertices."""
    patches = []
    dims = 3 if _is_3d(ax) else 2
    for ob in pb.obstacles:
        drawing = ob.drawing(dims)
        if drawing.plane is None:
            continue
        normal, offset = drawing.plane
        patch = scene.plane_patch(normal, offset, points)
        if _is_3d(ax):
            art = Poly3DCollection([patch], facecolor=_TABLE_COLOR, edgecolor="saddlebrown", alpha=0.35)
            ax.add_collection3d(art)
            art.set(label=_label(ob), gid=drawing.kind)
        else:
            ax.plot(*patch.T, color="saddlebrown", lw=3, label=_label(ob), gid=drawing.kind)
        patches.append(patch)
    return patches


def _draw_capsules(ax, pb, theta, color) -> np.ndarray | None:
    """The robot's link capsules at the pose θ (3-D wireframes, 2-D outlines), one collection with
    ``gid`` ``"capsules"``; return points bounding them, shape (4·capsules, dim), or None without any."""
    if not pb.capsules:
        return None
    ends = [scene.capsule_ends(pb.robot, c, theta) for c in pb.capsules]
    pairs = list(zip(ends, pb.capsules, strict=True))
    if _is_3d(ax):
        lines = [w for (a, b), c in pairs for w in capsule_wire(a, b, c.radius)]
        art = Line3DCollection(lines, colors=[color], lw=0.5, alpha=0.45)
        ax.add_collection3d(art)
    else:
        lines = [capsule_outline(a, b, c.radius) for (a, b), c in pairs]
        art = ax.add_collection(LineCollection(lines, colors=[color], lw=0.8, alpha=0.6))
    art.set_gid("capsules")
    radius = max(c.radius for c in pb.capsules)
    cores = np.array([p for pair in ends for p in pair])
    return np.vstack([cores - radius, cores + radius])


def _equal_3d(ax, points: np.ndarray, pad: float = 0.05) -> None:
    """Limits around ``points`` (k, 3) and a box aspect from their ranges: equal scale in x, y, z.

    ``pad`` is a margin on each side, a fraction of the largest range.
    """
    lo, hi = points.min(axis=0), points.max(axis=0)
    margin = pad * max(float((hi - lo).max()), 1e-9)
    lo, hi = lo - margin, hi + margin
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo))


def plot_arm(sol: Solution, frames: int = 12, ax=None, title: str | None = None) -> Figure:
    """The arm drawn at ``frames`` regular instants over the task path, with the obstacles.

    This is the paper's Fig. 1 (without inequality constraints) and Fig. 2 (with them) in one
    call. Planar robots are drawn in the plane, spatial ones (dim 3) in 3-D axes with equal
    scales: each snapshot is a stick figure through the robot's points (``robot.points``:
    ``joint1`` ... ``ee``), a line with ``gid`` ``"arm"``, and the problem's link capsules at that
    pose (one collection with ``gid`` ``"capsules"``: 3-D wireframes, 2-D outlines).

    The work cell is drawn with it, each obstacle from its own
    :meth:`~redres.model.world.Obstacle.drawing` (the artists' ``gid`` its kind): balls (discs in
    2-D, wire spheres in 3-D), boxes and cylinders (``"box"``, ``"cylinder"``: faces in 3-D, the
    outline in 2-D), capsule obstacles (``"capsule obstacle"``: a wireframe, an outline), and
    each half-space's plane under the scene (``"half-space"``: a translucent rectangle in 3-D, a
    line in 2-D; see :mod:`redres.reports.scene`). Self-collision has nothing to draw but the
    capsules; an obstacle without a drawing is refused (NotImplementedError), not guessed at.

    Args:
        sol: The solution.
        frames: Number of snapshots, at regular node indices from t₀ to t_f.
        ax: The axes to draw on (3-D axes for a spatial robot), or None for a new figure.
        title: The title; default the solver and the cost.

    Raises:
        InvalidOptionError: ``ax`` is 2-D for a spatial robot, or 3-D for a planar one.
    """
    pb = _problem(sol)
    three_d = pb.robot.dim == 3
    if ax is None:
        fig = plt.figure(figsize=(6.5, 6), constrained_layout=True)
        ax = fig.add_subplot(projection="3d" if three_d else None)
    _check_axes(ax, pb, "plot_arm")
    fig = ax.figure
    span = [_draw_scene(ax, pb, np.linspace(pb.t0, pb.tf, 200))]
    idx = np.linspace(0, sol.t.size - 1, frames).round().astype(int)
    colors = plt.cm.viridis(np.linspace(0, 1, frames))
    dims = 3 if three_d else 2
    for c, k in zip(colors, idx, strict=True):
        p = _chain(pb, sol.theta[k])
        ax.plot(*p.T[:dims], "-o", color=c, lw=2, ms=3, alpha=0.85, gid="arm")
        span.append(p[:, :dims])
        caps = _draw_capsules(ax, pb, sol.theta[k], c)
        if caps is not None:
            span.append(caps)
    span += _draw_planes(ax, pb, np.vstack(span))
    sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(sol.t[0], sol.t[-1]))
    fig.colorbar(sm, ax=ax, label="t [s]", shrink=0.8)
    ax.plot(*_chain(pb, sol.theta[0])[0, :dims].reshape(dims, 1), "ks", ms=8, label="base")
    if three_d:
        _equal_3d(ax, np.vstack(span))
    ax.legend(loc="upper left" if three_d else "lower left", fontsize="small")
    ax.set_title(title or f"{sol.label}: Q* = {sol.cost:.4g}")
    return fig


def animate(sol: Solution, interval: int = 40, trail: bool = True):
    """An animation of the arm along its motion (``matplotlib.animation.FuncAnimation``).

    One frame per node (``sol.t.size`` frames). Spatial robots (dim 3) are drawn in 3-D axes
    with equal scales (and without blitting, which 3-D axes do not support well).
    In a notebook show it with ``IPython.display.HTML(anim.to_jshtml())``; save it with
    ``anim.save("arm.gif", writer="pillow")`` (or ``"ffmpeg"`` for MP4 where installed).

    Args:
        sol: The solution.
        interval: Time between frames [ms].
        trail: Whether the end effector's path so far is drawn.
    """
    pb = _problem(sol)
    three_d = pb.robot.dim == 3
    fig = plt.figure(figsize=(5.5, 5.5), constrained_layout=True)
    ax = fig.add_subplot(projection="3d" if three_d else None)
    chain = np.array([_chain(pb, th) for th in sol.theta])  # (N+1, points, dim)
    shown = np.vstack(
        [_draw_scene(ax, pb, np.linspace(pb.t0, pb.tf, 200)), chain.reshape(-1, chain.shape[-1])]
    )
    shown = np.vstack([shown, *_draw_planes(ax, pb, shown)])
    if three_d:
        _equal_3d(ax, shown)
        (arm,) = ax.plot([], [], [], "-o", color="tab:blue", lw=3, ms=5)
        (path,) = ax.plot([], [], [], "-", color="tab:orange", lw=1.5)
        label = cast("Axes3D", ax).text2D(0.02, 0.95, "", transform=ax.transAxes)
    else:
        lo, hi = shown.min(0), shown.max(0)
        ax.set_xlim(lo[0] - 0.5, hi[0] + 0.5)
        ax.set_ylim(lo[1] - 0.5, hi[1] + 0.5)
        (arm,) = ax.plot([], [], "-o", color="tab:blue", lw=3, ms=5)
        (path,) = ax.plot([], [], "-", color="tab:orange", lw=1.5)
        label = ax.text(0.02, 0.95, "", transform=ax.transAxes)
    plt.close(fig)

    def draw(k):
        if three_d:
            cast("Line3D", arm).set_data_3d(*chain[k].T)
            if trail:
                cast("Line3D", path).set_data_3d(*chain[: k + 1, -1].T)
        else:
            arm.set_data(chain[k, :, 0], chain[k, :, 1])
            if trail:
                path.set_data(chain[: k + 1, -1, 0], chain[: k + 1, -1, 1])
        label.set_text(f"t = {sol.t[k]:.2f} s")
        return arm, path, label

    return animation.FuncAnimation(fig, draw, frames=sol.t.size, interval=interval, blit=not three_d)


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
    for s, lab in zip(sols, labels or [s.label for s in sols], strict=True):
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
    la, lb = labels or (a.label, b.label)
    fig, axs = plt.subplots(
        pb.n + 1, 1, figsize=(7, 1.5 * (pb.n + 1) + 0.6), sharex=True, constrained_layout=True
    )
    units = joint_units(pb.robot, pb.n)
    for i in range(pb.n):
        axs[i].plot(a.t, a.theta[:, i], lw=2.5, alpha=0.6, label=la)
        axs[i].plot(b.t, b.theta[:, i], "--", color="k", lw=1, label=lb)
        axs[i].set_ylabel(f"{pb.robot.joint_names[i]} [{units[i]}]")
        axs[i].grid(alpha=0.3)
    axs[0].legend(fontsize="small")
    axs[-1].semilogy(a.t, np.abs(a.theta - b.theta).max(axis=1) + 1e-17)
    axs[-1].set_ylabel("max |Δθ| [rad]")
    axs[-1].set_xlabel("t [s]")
    axs[-1].grid(alpha=0.3, which="both")
    return fig


def plot_solution(sol: Solution) -> Figure:
    """The arm snapshots, the joint angles and the joint rates of one solution in one figure.

    The arm is on the left (in 3-D axes for a spatial robot, see :func:`plot_arm`), one axes
    per joint angle and one for the joint rates on the right.
    """
    pb = _problem(sol)
    fig = plt.figure(figsize=(13, max(5.5, 0.9 * (pb.n + 1) + 1.0)), constrained_layout=True)
    gs = fig.add_gridspec(pb.n + 1, 2, width_ratios=[1.1, 1], height_ratios=[1] * pb.n + [2])
    plot_arm(sol, ax=fig.add_subplot(gs[:, 0], projection="3d" if pb.robot.dim == 3 else None))
    first = fig.add_subplot(gs[0, 1])
    axs = [first] + [fig.add_subplot(gs[i, 1], sharex=first) for i in range(1, pb.n + 1)]
    plot_joint_angles(sol, ax=np.array(axs[:-1]))
    plot_joint_rates(sol, ax=axs[-1])
    for a in axs[:-1]:
        a.tick_params(labelbottom=False)
        a.set_xlabel("")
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
