"""The arm in its work cell: snapshots along the motion and an animation, the volumes and
obstacles drawn as the verdict measures them, red where a check fails."""

from __future__ import annotations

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

from ...exceptions import InvalidOptionError
from ...model.world.drawing import Drawing, capsule_outline, capsule_wire
from ...results.solution import Solution
from .. import marks as _marks
from .. import scene
from .common import FAULT_ARM, FAULT_COLOR, faulty, headline, legend_outside, problem_of

__all__ = ["animate", "plot_arm"]


_OBSTACLE_STYLE = dict(color="tab:gray", alpha=0.4)

_TABLE_COLOR = "tan"

#: The marker of an offending robot point, by the kind of the failed check.
_FAULT_MARKERS = {
    "joint_limits": "o",
    "velocity_limits": "s",
    "acceleration_limits": "^",
    "obstacles": "X",
    "periodicity": "P",
    "rate_periodicity": "P",
}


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
        ax.plot(*seg.T, "-", color=FAULT_COLOR, lw=6, alpha=0.4, gid="fault", zorder=4)
        out.append(seg)
    if fault.points:
        xyz = at(fault.points)
        label = f"{fault.label} (worst: t = {mk.t[fault.worst]:.3g} s)"
        ax.plot(*xyz.T, ls="none", marker=_FAULT_MARKERS.get(fault.kind, "D"), ms=11, mfc="none",
                mec=FAULT_COLOR, mew=2.2, gid="fault", zorder=5,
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
    arm_label = "_nolegend_" if any(mk.at(k) for k in shown) else FAULT_ARM  # labelled by the caller
    for k in shown:
        for fault in mk.at(k):
            out += _mark_points(ax, pb, mk, fault, k, labelled)
    for k in mk.instants(shown):
        theta = mk.theta[k]
        p = _chain(pb, theta)[:, :dims]
        ax.plot(*p.T, "--o", color=FAULT_COLOR, lw=2, ms=3, alpha=0.9, gid="arm at fault", label=arm_label)
        arm_label = "_nolegend_"
        caps = _draw_capsules(ax, pb, theta, FAULT_COLOR, gid="capsules at fault")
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
    pb = problem_of(sol)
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
    mk, arm_label = _marks.marks_of(sol), FAULT_ARM
    for c, k in zip(colors, idx, strict=True):
        bad = faulty(mk, sol.t[k])
        p = _chain(pb, sol.theta[k])
        label, arm_label = (arm_label, "_nolegend_") if bad else ("_nolegend_", arm_label)
        ax.plot(
            *p.T[:dims],
            "-o",
            color=FAULT_COLOR if bad else c,
            lw=2,
            ms=3,
            alpha=0.85,
            gid="arm",
            label=label,
        )
        span.append(p[:, :dims])
        caps = _draw_capsules(ax, pb, sol.theta[k], FAULT_COLOR if bad else c)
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
    legend_outside(ax)
    ax.set_title(f"{title or f'{sol.label}: Q* = {sol.cost:.4g}'}\n{headline(mk)}")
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
    pb = problem_of(sol)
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
    (spots,) = ax.plot(*([[]] * pb.robot.dim), "o", ms=12, mfc="none", mec=FAULT_COLOR, mew=2.2, gid="fault")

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
        arm.set_color(FAULT_COLOR if bad else "tab:blue")
        label.set_text(f"t = {sol.t[k]:.2f} s" + (f"   {bad}" if bad else ""))
        label.set_color(FAULT_COLOR if bad else "k")
        return arm, path, label, spots

    return animation.FuncAnimation(fig, draw, frames=sol.t.size, interval=interval, blit=not three_d)
