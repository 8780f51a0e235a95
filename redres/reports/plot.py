"""Figures and animations of solutions (the only module that imports matplotlib).

Every function returns the :class:`matplotlib.figure.Figure` it drew on (or the animation),
so that notebooks show it and scripts can ``fig.savefig(...)`` it.

Every figure of a motion shows its verdict (:mod:`redres.reports.marks`: each failed check, where
and when): the arm red at the instants a check fails, with the offending joint, link or point
marked, and at each failed check's worst instant; the over-limit stretches of the joint and rate
curves red and shaded, beside the limit lines; ``feasible`` or ``infeasible: <failed checks>``
in the title. Legends sit outside the axes, where they cover no data.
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
from . import marks as _marks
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
#: The color of whatever the verdict fails: the arm at those instants, the offending points, the
#: over-limit stretches of the joint curves (the arm's time colors, viridis, have no red).
_FAULT_COLOR = "tab:red"
_FAULT_ARM = "arm where a check fails"
#: The marker of an offending robot point, by the kind of the failed check.
_FAULT_MARKERS = {
    "joint_limits": "o",
    "velocity_limits": "s",
    "acceleration_limits": "^",
    "obstacles": "X",
    "periodicity": "P",
    "rate_periodicity": "P",
}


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
    follows the data; a limited side shows the motion beyond it too. Where the verdict finds a
    joint beyond its limit (at the nodes or the samples between them), that stretch of the motion
    is drawn thick and red (gid ``"over limit"``) and shaded (gid ``"fault span"``); an open cycle
    is a red dot at t_f. The first axes' title says whether ``joint_limits`` held, or where it
    failed, by how much and when.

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
    mk = _marks.marks_of(sol)
    for i, a in enumerate(axs[: pb.n]):
        a.plot(sol.t, sol.theta[:, i], label=label or sol.label)
        if pb.joint_limits is not None:
            lo, hi = float(pb.joint_limits[0][i]), float(pb.joint_limits[1][i])
            _bands(a, lo, hi, sol.t)
            q = sol.theta[:, i] if mk is None else mk.theta[:, i]  # beyond a limit between the nodes too
            a.set_ylim(
                (min(lo, q.min()) if np.isfinite(lo) else sol.theta[:, i].min()) - 0.3,
                (max(hi, q.max()) if np.isfinite(hi) else sol.theta[:, i].max()) + 0.3,
            )
        if mk is not None:
            _stretches(a, mk, mk.where(("joint_limits", "periodicity"), joint=i), mk.theta.T)
        a.set_ylabel(f"{pb.robot.joint_names[i]} [{units[i]}]")
        a.grid(alpha=0.3)
    axs[min(pb.n, len(axs)) - 1].set_xlabel("t [s]")
    axs[0].set_title(
        "joint angles (shaded: beyond the joint limits)\n" + _check_line(mk, "joint_limits", "joint limits")
    )
    return fig


def plot_joint_rates(sol: Solution, ax=None, label: str | None = None) -> Figure:
    """Joint rates θ̇_i(t) [rad/s] against time, with the velocity-limit bands shaded.

    The rates are continuous (the controls are a first-order hold): they are drawn from the
    model integrated at eight samples per interval (:meth:`Solution.sample`), not from the nodes.
    The limits are dashed lines; where the verdict finds a rate beyond its limit, that stretch is
    drawn thick and red (gid ``"over limit"``) and shaded (gid ``"fault span"``), and the title
    says where ``velocity_limits`` failed. The legend is outside the axes, on the right.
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
    mk = _marks.marks_of(sol)
    if mk is not None:
        rates = np.asarray(sol.measurement.rate, float)  # the verdict's rates at its instants
        faults = mk.where(("velocity_limits", "rate_periodicity"))
        _stretches(ax, mk, faults, rates)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint rate [rad/s]")
    ax.set_title(
        "joint rates (shaded: beyond the velocity limits)\n"
        + _check_line(mk, "velocity_limits", "velocity limits")
    )
    ax.grid(alpha=0.3)
    _legend_outside(ax)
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


def _draw_capsules(ax, pb, theta, color, gid: str = "capsules") -> np.ndarray | None:
    """The robot's link capsules at the pose θ (3-D wireframes, 2-D outlines), one collection with
    ``gid`` ``"capsules"`` (or ``gid``); return points bounding them, shape (4·capsules, dim), or
    None without any."""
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
    art.set_gid(gid)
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


# -- the verdict's marks: where and when a check fails (redres.reports.marks) ------------------
def _headline(mk: _marks.Marks | None) -> str:
    """``feasible`` / ``infeasible: <failed checks>`` (or why there is no verdict to show)."""
    return "verdict not measured (poses only)" if mk is None else mk.headline()


def _faulty(mk: _marks.Marks | None, t: float) -> bool:
    """Whether a check fails at the verdict's instant nearest to ``t``."""
    return mk is not None and bool(mk.at(mk.index(t)))


def _legend_outside(ax, **kw) -> None:
    """The axes' legend to the right of it, outside the data (constrained layout makes room)."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize="small", **kw)


def _mark_points(ax, pb, mk: _marks.Marks, fault: _marks.Fault, k: int, labelled: set) -> list[np.ndarray]:
    """Mark ``fault`` on the arm at the verdict's instant ``k`` (gid ``"fault"``): its points by the
    check's kind (a ring for a joint limit, a square for a rate, a cross for an obstacle, ...) and
    a thick line along its links; the first mark of each fault is labelled for the legend, with
    the instant of its worst. Returns the points marked."""
    theta, dims = mk.theta[k], pb.robot.dim
    at = lambda names: np.array([np.asarray(pb.robot.point(p, theta), float).ravel()[:dims] for p in names])
    out = []
    for a, b in fault.links:
        seg = at((a, b))
        ax.plot(*seg.T, "-", color=_FAULT_COLOR, lw=6, alpha=0.4, gid="fault", zorder=4)
        out.append(seg)
    if fault.points:
        xyz = at(fault.points)
        label = f"{fault.label} (worst: t = {mk.t[fault.worst]:.3g} s)"
        ax.plot(*xyz.T, ls="none", marker=_FAULT_MARKERS.get(fault.kind, "D"), ms=11, mfc="none",
                mec=_FAULT_COLOR, mew=2.2, gid="fault", zorder=5,
                label=label if fault.label not in labelled else "_nolegend_")  # fmt: skip
        labelled.add(fault.label)
        out.append(xyz)
    return out


def _draw_faults(ax, pb, mk: _marks.Marks | None, drawn: np.ndarray) -> list[np.ndarray]:
    """Mark the verdict's failures on the arm: at the drawn instants ``drawn`` [s] where a check
    fails (the caller draws those snapshots red), the offending points and links; then the arm at
    the instants :meth:`Marks.instants <redres.reports.marks.Marks.instants>` adds (each failed
    check's worst, each row's worst that no other shows; red, dashed, gid ``"arm at fault"``,
    between the nodes where the verdict measured it there) with its offending points and links.
    Returns the points drawn (for the limits of 3-D axes)."""
    if mk is None or not mk.faults:
        return []
    dims = pb.robot.dim
    shown = sorted({mk.index(t) for t in drawn})
    out: list[np.ndarray] = []
    labelled: set[str] = set()
    arm_label = "_nolegend_" if any(mk.at(k) for k in shown) else _FAULT_ARM  # labelled by the caller
    for k in shown:
        for fault in mk.at(k):
            out += _mark_points(ax, pb, mk, fault, k, labelled)
    for k in mk.instants(shown):
        theta = mk.theta[k]
        p = _chain(pb, theta)[:, :dims]
        ax.plot(*p.T, "--o", color=_FAULT_COLOR, lw=2, ms=3, alpha=0.9, gid="arm at fault", label=arm_label)
        arm_label = "_nolegend_"
        caps = _draw_capsules(ax, pb, theta, _FAULT_COLOR, gid="capsules at fault")
        out += [p] if caps is None else [p, caps]
        for fault in mk.at(k):
            out += _mark_points(ax, pb, mk, fault, k, labelled)
    return out


def _fault_frames(pb, mk: _marks.Marks | None, t: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """For each node time of ``t``: the checks failing there (``""`` if none) and the offending
    robot points there, shape (k, dim) (what :func:`animate` marks on each frame)."""
    out = []
    for tk in t:
        if mk is None:
            out.append(("", np.zeros((0, pb.robot.dim))))
            continue
        k = mk.index(tk)
        faults = mk.at(k)
        names = [p for f in faults for p in f.points]
        xyz = [np.asarray(pb.robot.point(p, mk.theta[k]), float).ravel() for p in names]
        checks = ", ".join(dict.fromkeys(f.check for f in faults))
        out.append((checks, np.array(xyz).reshape(-1, pb.robot.dim)))
    return out


def _limit_lines(ax, pb, i: int) -> None:
    """Joint ``i``'s finite position limits as dashed red lines (gid ``"limit"``)."""
    if pb.joint_limits is None:
        return
    for bound in (pb.joint_limits[0][i], pb.joint_limits[1][i]):
        if np.isfinite(bound):
            ax.axhline(float(bound), color=_FAULT_COLOR, lw=0.8, ls="--", gid="limit")


def _stretches(ax, mk: _marks.Marks, faults: list[_marks.Fault], series: np.ndarray) -> None:
    """Highlight the over-limit stretches of the joints' ``faults`` on a panel against time: the
    joint's curve ``series[joint]`` ((n, K): at the verdict's instants) drawn thick and red where
    it is beyond (gid ``"over limit"``), and the stretches shaded (``axvspan``, gid ``"fault span"``)."""
    for fault in faults:
        y = np.where(fault.over, series[fault.joint], np.nan)
        ax.plot(mk.t, y, "-", color=_FAULT_COLOR, lw=3.5, alpha=0.9, gid="over limit", solid_capstyle="round")
        if fault.over.sum() == 1:  # one instant (a seam): a marker, or no line would show
            k = int(np.flatnonzero(fault.over)[0])
            ax.plot(mk.t[k], series[fault.joint][k], "o", color=_FAULT_COLOR, ms=7, gid="over limit")
        for a, b in mk.spans(fault.over):
            ax.axvspan(a, b, color=_FAULT_COLOR, alpha=0.12, lw=0, gid="fault span")


def _check_line(mk: _marks.Marks | None, name: str, what: str) -> str:
    """One line on a check of the verdict for a panel's title: failed (where, how much, when), held
    or not measured."""
    if mk is None:
        return "verdict not measured (poses only)"
    if name not in mk.verdict:
        return f"no {what}"
    c = mk.verdict[name]
    if c.passed:
        return f"{name} held"
    worst = f", worst at t = {c.worst_time:.3g} s" if c.worst_time is not None else ""
    return f"{name} FAILED: {c.detail} by {c.value:.2g} {c.unit}{worst}"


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

    The verdict is drawn with it (:mod:`redres.reports.marks`): a snapshot at an instant where a
    check fails is red; at each failed check's worst instant that no snapshot shows, the arm is
    drawn too (red, dashed, gid ``"arm at fault"``, between the nodes where the verdict measured
    it there); on these the offending parts are marked (gid ``"fault"``): a ring at a joint beyond
    its limit, a square at a joint over its rate limit, a cross at a point inside an obstacle, a
    thick line along the link concerned, each named in the legend with its worst instant. The
    title's second line is ``feasible`` or ``infeasible: <failed checks>``. The legend is outside
    the axes, the time colorbar under them.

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
        fig = plt.figure(figsize=(9.5, 6), constrained_layout=True)
        ax = fig.add_subplot(projection="3d" if three_d else None)
    _check_axes(ax, pb, "plot_arm")
    fig = ax.figure
    span = [_draw_scene(ax, pb, np.linspace(pb.t0, pb.tf, 200))]
    idx = np.linspace(0, sol.t.size - 1, frames).round().astype(int)
    colors = plt.cm.viridis(np.linspace(0, 1, frames))
    dims = 3 if three_d else 2
    mk, arm_label = _marks.marks_of(sol), _FAULT_ARM
    for c, k in zip(colors, idx, strict=True):
        bad = _faulty(mk, sol.t[k])
        p = _chain(pb, sol.theta[k])
        label, arm_label = (arm_label, "_nolegend_") if bad else ("_nolegend_", arm_label)
        ax.plot(
            *p.T[:dims],
            "-o",
            color=_FAULT_COLOR if bad else c,
            lw=2,
            ms=3,
            alpha=0.85,
            gid="arm",
            label=label,
        )
        span.append(p[:, :dims])
        caps = _draw_capsules(ax, pb, sol.theta[k], _FAULT_COLOR if bad else c)
        if caps is not None:
            span.append(caps)
    span += _draw_faults(ax, pb, mk, sol.t[idx])
    span += _draw_planes(ax, pb, np.vstack(span))
    sm = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(sol.t[0], sol.t[-1]))
    fig.colorbar(sm, ax=ax, label="t [s]", shrink=0.8, location="bottom", aspect=40)
    ax.plot(*_chain(pb, sol.theta[0])[0, :dims].reshape(dims, 1), "ks", ms=8, label="base")
    if three_d:
        _equal_3d(ax, np.vstack(span))
    ax.set_anchor("W")  # an equal aspect shrinks the axes towards its legend, not away from it
    _legend_outside(ax)
    ax.set_title(f"{title or f'{sol.label}: Q* = {sol.cost:.4g}'}\n{_headline(mk)}")
    return fig


def animate(sol: Solution, interval: int = 40, trail: bool = True):
    """An animation of the arm along its motion (``matplotlib.animation.FuncAnimation``).

    One frame per node (``sol.t.size`` frames). Spatial robots (dim 3) are drawn in 3-D axes
    with equal scales (and without blitting, which 3-D axes do not support well).
    In a notebook show it with ``IPython.display.HTML(anim.to_jshtml())``; save it with
    ``anim.save("arm.gif", writer="pillow")`` (or ``"ffmpeg"`` for MP4 where installed).
    At a node where a check of the verdict fails the arm is red, the offending points are
    ringed and the failed checks follow the time.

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
    faults = _fault_frames(pb, _marks.marks_of(sol), sol.t)
    (spots,) = ax.plot(*([[]] * pb.robot.dim), "o", ms=12, mfc="none", mec=_FAULT_COLOR, mew=2.2, gid="fault")

    def draw(k):
        bad, spot = faults[k]
        if three_d:
            cast("Line3D", arm).set_data_3d(*chain[k].T)
            cast("Line3D", spots).set_data_3d(*spot.T)
            if trail:
                cast("Line3D", path).set_data_3d(*chain[: k + 1, -1].T)
        else:
            arm.set_data(chain[k, :, 0], chain[k, :, 1])
            spots.set_data(spot[:, 0], spot[:, 1])
            if trail:
                path.set_data(chain[: k + 1, -1, 0], chain[: k + 1, -1, 1])
        arm.set_color(_FAULT_COLOR if bad else "tab:blue")
        label.set_text(f"t = {sol.t[k]:.2f} s" + (f"   {bad}" if bad else ""))
        label.set_color(_FAULT_COLOR if bad else "k")
        return arm, path, label, spots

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
    """Joint angles of two solutions on the same axes, and their difference [rad].

    The joint limits are dashed lines, each solution's over-limit stretches red (as in
    :func:`plot_joint_angles`), and the title gives both verdicts."""
    pb = _problem(a)
    la, lb = labels or (a.label, b.label)
    fig, axs = plt.subplots(
        pb.n + 1, 1, figsize=(7, 1.5 * (pb.n + 1) + 0.6), sharex=True, constrained_layout=True
    )
    units = joint_units(pb.robot, pb.n)
    marks = [_marks.marks_of(a), _marks.marks_of(b)]
    for i in range(pb.n):
        axs[i].plot(a.t, a.theta[:, i], lw=2.5, alpha=0.6, label=la)
        axs[i].plot(b.t, b.theta[:, i], "--", color="k", lw=1, label=lb)
        _limit_lines(axs[i], pb, i)
        for mk in marks:
            if mk is not None:
                _stretches(axs[i], mk, mk.where(("joint_limits",), joint=i), mk.theta.T)
        axs[i].set_ylabel(f"{pb.robot.joint_names[i]} [{units[i]}]")
        axs[i].grid(alpha=0.3)
    _legend_outside(axs[0])
    axs[0].set_title(f"{la}: {_headline(marks[0])}\n{lb}: {_headline(marks[1])}", fontsize="medium")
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
    fig = plt.figure(figsize=(16, max(6.5, 1.0 * (pb.n + 1) + 1.5)), constrained_layout=True)
    gs = fig.add_gridspec(pb.n + 1, 2, width_ratios=[1.3, 1], height_ratios=[1] * pb.n + [2])
    plot_arm(sol, ax=fig.add_subplot(gs[:, 0], projection="3d" if pb.robot.dim == 3 else None))
    first = fig.add_subplot(gs[0, 1])
    axs = [first] + [fig.add_subplot(gs[i, 1], sharex=first) for i in range(1, pb.n + 1)]
    plot_joint_angles(sol, ax=np.array(axs[:-1]))
    plot_joint_rates(sol, ax=axs[-1])
    for a in axs[:-1]:
        a.tick_params(labelbottom=False)
        a.set_xlabel("")
    return fig


#: How a stage-2 answer was made (``SearchResult.best_origin``), for the landscape's legend.
_ORIGINS = {
    "evaluation": "as solved",
    "refinement": "its pose refined",
    "penalties": "made feasible by raised penalties",
    "hard": "made feasible by hard constraints",
}


def landscape_classes(evaluations, verdicts: Sequence[bool | None] | None = None) -> dict[str, np.ndarray]:
    """What each stage-2 evaluation is, as :func:`plot_landscape` draws it: one boolean mask
    (len(evaluations),) per class, the classes disjoint and covering every evaluation.

    Solved (a finite Q*, drawn on the branch's curve): ``feasible`` (converged, and its motion's
    verdict holds), ``infeasible`` (converged, the verdict fails), ``unjudged`` (converged, no
    verdict), ``unconverged`` (a finite Q* from a solve that did not converge). Not solved (no
    Q*, a rug along the bottom): ``infeasible_start`` (θ(t₀) violates a joint limit or an
    obstacle, so it was skipped: status ``infeasible start``), ``unreachable`` (no pose has this
    α) and ``failed`` (the solve raised or returned no cost).

    Args:
        evaluations: The :class:`~redres.drivers.stage2.checkpoint.Evaluation` s.
        verdicts: Whether each motion's verdict holds (None: not judged); default each
            evaluation's own :attr:`~redres.drivers.stage2.checkpoint.Evaluation.feasible`
            (its verdict on the limits the problem penalizes only).
    """
    cost = np.array([e.cost for e in evaluations], dtype=float)
    converged = np.array([bool(e.converged) for e in evaluations], dtype=bool)
    verdict = [e.feasible for e in evaluations] if verdicts is None else list(verdicts)
    status = np.array([e.status for e in evaluations], dtype=object)
    solved = np.isfinite(cost)
    judged = np.array([v is not None for v in verdict], dtype=bool)
    feasible = np.array([v is True for v in verdict], dtype=bool)
    skipped = ~solved & (status == "infeasible start")
    unreachable = ~solved & (status == "unreachable")
    return {
        "feasible": solved & converged & feasible,
        "infeasible": solved & converged & judged & ~feasible,
        "unjudged": solved & converged & ~judged,
        "unconverged": solved & ~converged,
        "infeasible_start": skipped,
        "unreachable": unreachable,
        "failed": ~solved & ~skipped & ~unreachable,
    }


def landscape_verdicts(result) -> list[bool | None]:
    """Whether each evaluation's motion is feasible by its whole verdict, at the answer's
    tolerances, as :attr:`SearchResult.best <redres.SearchResult>` is judged: the motion is
    integrated again from its θ(t₀) and controls. An evaluation's own ``feasible`` judges only
    the limits the problem penalizes (a search ranks by those); it is used where the controls
    are not kept, or the result has no problem (``result.manifold.problem``)."""
    problem = getattr(getattr(result, "manifold", None), "problem", None)
    tolerances = result.best.tolerances
    out: list[bool | None] = []
    for e in result.evaluations:
        if problem is None or e.v is None or not np.isfinite(e.cost):
            out.append(e.feasible)
            continue
        info = dict(converged=e.converged, status=e.status, message="", solver="stage 2 evaluation")
        sol = Solution.from_controls(problem, e.v, theta0=e.theta0, tolerances=tolerances, **info)
        out.append(sol.feasible)
    return out


def _clear_bottom(ax, y: np.ndarray, share: float) -> None:
    """Lower the bottom of the y axis (linear or log) so that the data ``y`` start above the
    bottom ``share`` of the axes, where the rug of unsolved starts is drawn."""
    y = y[np.isfinite(y)]
    if not y.size:
        return
    log = ax.get_yscale() == "log"
    f = (lambda v: np.log(v)) if log else (lambda v: v)
    lo, hi = f(float(y.min())), f(ax.get_ylim()[1])
    if hi <= lo:
        hi = lo + 1.0
    bottom = (lo - share * hi) / (1.0 - share)
    ax.set_ylim(bottom=float(np.exp(bottom)) if log else float(bottom))


def plot_landscape(result, ax=None) -> Figure:
    """The stage-2 landscape Q*_min(α) over the self-motion manifold, each evaluation drawn as what
    it is (:func:`landscape_classes`) and the answer marked.

    On each branch's curve: a green dot where the solved motion is feasible (its whole verdict
    holds, :func:`landscape_verdicts`), a red cross where it fails, a hollow diamond where the
    solve did not converge. Starts that were not solved are a rug along the bottom, one row per
    branch in the branch's color: ``|`` where θ(t₀) itself violates a limit or an obstacle
    (skipped), ``1`` where no pose has this α, ``x`` where the solve failed. The star is
    ``result.best`` (gold when feasible, white when not; the legend says how it was made, and
    the title gives its verdict). The legend is outside the axes.

    Args:
        result: A :class:`~redres.SearchResult` (one-dimensional α).
    """
    fig, ax = _axes(ax, figsize=(10, 4.5))
    ev = result.evaluations
    alpha = np.array([e.alpha[0] for e in ev], dtype=float)
    cost = np.array([e.cost for e in ev], dtype=float)
    branch = np.array([e.branch for e in ev])
    cls = landscape_classes(ev, landscape_verdicts(result))
    solved = np.isfinite(cost)
    styles = {  # class: (marker, style, legend label)
        "feasible": ("o", dict(ms=5, color="tab:green"), "solved: motion feasible (verdict holds)"),
        "infeasible": (
            "x",
            dict(ms=6, mew=1.6, color="tab:red"),
            "solved: motion infeasible (verdict fails)",
        ),
        "unjudged": ("o", dict(ms=5, mfc="none", color="tab:gray"), "solved: not judged"),
        "unconverged": ("D", dict(ms=5, mfc="none", color="tab:orange"), "solve did not converge"),
    }
    rugs = {
        "infeasible_start": ("|", "not solved: start pose violates a limit or an obstacle"),
        "unreachable": ("1", "not solved: no pose at this α"),
        "failed": ("x", "not solved: the solve failed"),
    }
    branches = sorted(set(branch.tolist()))
    for row, b in enumerate(branches):
        on = branch == b
        sel = on & solved
        order = np.argsort(alpha[sel])
        (curve,) = ax.plot(alpha[sel][order], cost[sel][order], "-", lw=1, label=f"branch {b:+d}")
        for name, (marker, style, _) in styles.items():
            pick = on & cls[name]
            ax.plot(alpha[pick], cost[pick], marker, ls="none", gid=f"landscape {name}", **style)
        for name, (marker, _) in rugs.items():
            pick = on & cls[name]
            rug = np.full(pick.sum(), 0.03 + 0.045 * row)  # axes fraction: a row per branch
            ax.plot(alpha[pick], rug, marker, ms=9, mew=1.4, color=curve.get_color(),
                    transform=ax.get_xaxis_transform(), gid=f"landscape {name}")  # fmt: skip
    for name, (marker, style, label) in styles.items():  # the legend: the classes that occur
        if cls[name].any():
            ax.plot([], [], marker, ls="none", label=label, **style)
    for name, (marker, label) in rugs.items():
        if cls[name].any():
            ax.plot([], [], marker, ms=9, mew=1.4, color="k", ls="none", label=f"{label} (a row per branch)")
    best = result.best
    ok = bool(best.feasible)
    origin = _ORIGINS.get(result.best_origin, result.best_origin)
    star = f"best: {'feasible' if ok else 'infeasible'}, Q* = {best.cost:.4g} ({origin})"
    ax.plot(result.alpha[0], best.cost, "*", ms=18, mec="k", color="gold" if ok else "white",
            gid="landscape best", label=star)  # fmt: skip
    if (cost[solved] > 0).all() and best.cost > 0:
        ax.set_yscale("log")
    _clear_bottom(ax, np.append(cost[solved], best.cost), 0.06 + 0.045 * len(branches))
    ax.set_xlabel("α: absolute angle of the last link at t₀ [rad]")
    ax.set_ylabel("Q*_min(α)")
    ax.grid(alpha=0.3, which="both")
    _legend_outside(ax)
    verdict = "feasible" if ok else "infeasible: " + ", ".join(c.name for c in best.verdict.failed)
    ax.set_title(f"stage 2 landscape ({result.method}, {len(ev)} evaluations)\nbest: {verdict}")
    return fig
