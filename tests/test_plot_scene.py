"""The work cell in the figures: planes, boxes, capsule obstacles and link capsules where the model
has them (vertices checked against the volumes' own geometry, computed here by hand)."""

import dataclasses

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from mpl_toolkits.mplot3d import proj3d

import redres as rr
from redres import plot
from redres.model.world import box as boxes
from redres.model.world import drawing
from redres.reports import scene


def _segment_distance(x, a, b):
    """Distance of each row of x from the segment a–b (by hand: the clamped projection)."""
    d = b - a
    s = np.clip((x - a) @ d / max(d @ d, 1e-300), 0.0, 1.0)
    return np.linalg.norm(x - (a + s[:, None] * d), axis=1)


def _rotation_2d(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def _solution(problem, theta=None):
    """The problem's motion with the null-space controls at zero (integrated), or the poses
    ``theta`` (N + 1, n) as they are (nothing built: a figure needs the poses only)."""
    if theta is None:
        v = np.zeros((problem.N + 1, problem.n - problem.task.dim))
        return rr.Solution.from_controls(problem, v, converged=True, status="", message="", solver="test")
    zeros = np.zeros((problem.N + 1, 0))
    return rr.Solution(
        t=problem.t, theta=theta, penalty_state=zeros, u=zeros, v=zeros, cost=0.0, cost_terms={},
        converged=True, status="", message="", solver="test", problem=problem,
    )  # fmt: skip


# -- the geometry the figures draw -------------------------------------------------------------
@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (0.3, -0.2, 1.0), (1.0, 0.0, 0.0), (0.6, 0.8)])
def test_the_plane_patch_lies_on_the_plane_and_covers_the_scene(normal):
    n = np.array(normal) / np.linalg.norm(normal)
    points = np.random.default_rng(1).uniform(-1.0, 2.0, (30, n.size))
    patch = scene.plane_patch(n, 0.4, points)
    assert patch.shape == ((4, 3) if n.size == 3 else (2, 2))
    np.testing.assert_allclose(patch @ n - 0.4, 0.0, atol=1e-12)
    # every scene point's projection onto the plane falls inside the patch (with the margin)
    foot = points - np.outer(points @ n - 0.4, n)
    if n.size == 2:
        t = (patch[1] - patch[0]) / np.linalg.norm(patch[1] - patch[0])
        s = (foot - patch[0]) @ t
        assert s.min() > 0 and s.max() < np.linalg.norm(patch[1] - patch[0])
    else:
        e1, e2 = patch[1] - patch[0], patch[3] - patch[0]
        assert abs(e1 @ e2) < 1e-12  # a rectangle
        s, u = (foot - patch[0]) @ e1 / (e1 @ e1), (foot - patch[0]) @ e2 / (e2 @ e2)
        assert s.min() > 0 and s.max() < 1 and u.min() > 0 and u.max() < 1


def test_box_corners_and_faces_are_the_boxs():
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # 90° about z
    box = rr.BoxObstacle(center=(0.5, 0.3, 0.15), half_extents=(0.1, 0.08, 0.15), rotation=R)
    corners = boxes.box_corners(box)
    by_hand = {
        (0.5 + sy * 0.08, 0.3 + sx * 0.1, 0.15 + sz * 0.15)
        for sx in (-1, 1)
        for sy in (-1, 1)
        for sz in (-1, 1)
    }
    got = {tuple(np.round(c, 12) + 0.0) for c in corners}
    assert got == {tuple(np.round(c, 12) + 0.0) for c in by_hand}
    faces = boxes.box_faces(box)
    assert len(faces) == 6
    for f in faces:  # a planar rectangle of four corners, its edges along the box's sides
        edges = np.linalg.norm(np.diff(np.vstack([f, f[:1]]), axis=0), axis=1)
        np.testing.assert_allclose(edges[0], edges[2], atol=1e-12)
        np.testing.assert_allclose(edges[1], edges[3], atol=1e-12)
        assert set(np.round(edges, 12)) <= {0.16, 0.2, 0.3}


def test_capsule_wire_and_outline_vertices_are_at_the_radius():
    a, b = np.array([0.1, -0.2, 0.4]), np.array([0.5, 0.3, 0.2])
    wire = drawing.capsule_wire(a, b, 0.07)
    assert len(wire) == 5
    for line in wire:
        np.testing.assert_allclose(_segment_distance(line, a, b), 0.07, atol=1e-12)
        np.testing.assert_allclose(line[0], line[-1], atol=1e-12)  # closed
    a2, b2 = np.array([1.0, 2.0]), np.array([2.0, 1.5])
    outline = drawing.capsule_outline(a2, b2, 0.3)
    np.testing.assert_allclose(_segment_distance(outline, a2, b2), 0.3, atol=1e-12)
    assert outline[:, 0].max() == pytest.approx(b2[0] + 0.3, abs=1e-3)  # the cap round b reaches out
    ball = drawing.capsule_outline(a2, a2, 0.3)  # the same point twice: a circle
    np.testing.assert_allclose(np.linalg.norm(ball - a2, axis=1), 0.3, atol=1e-12)


# -- planar: the figure's artists --------------------------------------------------------------
@pytest.fixture(scope="module")
def planar_cell():
    base = rr.examples.paper_problem(constraints=True)
    caps = (rr.Capsule("link2", ("joint2", "joint3"), 0.2), rr.Capsule("link3", ("joint3", "ee"), 0.15))
    obstacles = (
        rr.HalfSpaceObstacle((0.2, 1.0), -2.0, name="floor"),
        rr.BoxObstacle((4.0, 2.5), (0.5, 0.3), rotation=_rotation_2d(0.5), name="crate"),
        rr.CapsuleObstacle((3.5, -2.5), (4.5, -3.0), 0.25, links=("link3",), name="bar"),
        rr.BallObstacle((0.5, 3.5), 0.4, name="ball"),
    )
    pb = base.replace(
        N=10,
        obstacles=obstacles,
        obstacle_penalty="depth",
        state_penalty_weights=100.0,  # one weight per row: the rows changed with the obstacles
        capsules=caps,
        self_collision=False,
    )
    return _solution(pb)


def test_plot_arm_in_2d_draws_the_work_cell(planar_cell):
    pb = planar_cell.problem
    floor, _, bar, _ = pb.obstacles
    ax = plot.plot_arm(planar_cell, frames=3).axes[0]
    by_gid = {}
    for art in [*ax.lines, *ax.patches, *ax.collections]:
        by_gid.setdefault(art.get_gid(), []).append(art)
    (line,) = by_gid["half-space"]  # the floor: a line on n·x = offset
    xy = np.column_stack(line.get_data())
    np.testing.assert_allclose(xy @ floor.normal - floor.offset, 0.0, atol=1e-12)
    assert line.get_label() == "obstacle floor (against all capsules)"
    (box,) = by_gid["box"]
    drawn = box.get_xy()[:4]
    R = _rotation_2d(0.5)
    by_hand = [
        np.array([4.0, 2.5]) + R @ (s * np.array([0.5, 0.3])) for s in ((-1, -1), (-1, 1), (1, 1), (1, -1))
    ]
    np.testing.assert_allclose(drawn, by_hand, atol=1e-12)  # the corners, in order round the box
    (cap,) = by_gid["capsule obstacle"]
    np.testing.assert_allclose(_segment_distance(cap.get_xy(), bar.a, bar.b), 0.25, atol=1e-12)
    assert cap.get_label() == "obstacle bar (against link3)"
    assert [c.get_label() for c in ax.patches if isinstance(c, plt.Circle)] == [
        "obstacle ball (against all capsules)"
    ]
    # the link capsules at the three drawn frames (nodes 0, 5, 10), outlines at the radius from the core
    links = by_gid["capsules"]
    assert len(links) == 3
    for coll, k in zip(links, (0, 5, 10), strict=True):
        segs = coll.get_segments()
        assert len(segs) == 2
        for seg, c in zip(segs, pb.capsules, strict=True):
            a, b = (np.asarray(pb.robot.point(p, planar_cell.theta[k]), float).ravel() for p in c.points)
            np.testing.assert_allclose(_segment_distance(np.asarray(seg), a, b), c.radius, atol=1e-12)
    plt.close("all")


# -- spatial: the Panda with a table, a box and its link capsules -------------------------------
@pytest.fixture(scope="module")
def panda_cell():
    base = rr.examples.panda_problem(N=8)
    caps = (
        rr.Capsule("upper_arm", ("joint2", "joint3"), 0.07),
        rr.Capsule("forearm", ("joint4", "joint5"), 0.065),
        rr.Capsule("hand", ("joint7", "ee"), 0.05),
    )
    table = rr.HalfSpaceObstacle((0.0, 0.0, 1.0), 0.1, name="table")
    box = rr.BoxObstacle((0.5, 0.35, 0.25), (0.1, 0.08, 0.15), name="box")
    pb = base.replace(
        obstacles=(table, box),
        obstacle_penalty="depth",
        state_penalty_weights=100.0,
        capsules=caps,
        self_collision=False,
    )
    swing = np.linspace(0.0, 1.0, pb.N + 1)[:, None] * np.array([0.6, 0.2, 0.0, 0.3, 0.0, -0.2, 0.0])
    return _solution(pb, np.asarray(pb.theta0) + swing)


def _projected(ax, points):
    x, y, _ = proj3d.proj_transform(*np.asarray(points, float).T, ax.get_proj())
    return np.column_stack([x, y])


def _lift(ax, xy, z):
    """The points at height z that the axes' projection puts at the 2-D points xy (k, 2)."""
    M = ax.get_proj()
    out = []
    for X, Y in xy:
        A = np.array([M[0, :2] - X * M[3, :2], M[1, :2] - Y * M[3, :2]])
        rhs = -np.array(
            [
                (M[0, 2] - X * M[3, 2]) * z + M[0, 3] - X * M[3, 3],
                (M[1, 2] - Y * M[3, 2]) * z + M[1, 3] - Y * M[3, 3],
            ]
        )
        out.append([*np.linalg.solve(A, rhs), z])
    return np.array(out)


def test_plot_arm_in_3d_draws_the_table_the_box_and_the_capsules(panda_cell):
    pb = panda_cell.problem
    fig = plot.plot_arm(panda_cell, frames=2)
    ax = fig.axes[0]
    fig.canvas.draw()  # the 3-D collections project their vertices
    by_gid = {}
    for art in ax.collections:
        by_gid.setdefault(art.get_gid(), []).append(art)
    # the table's patch, drawn on the plane z = 0.1: its corners lifted onto that plane in this view
    # are projected where the patch is drawn in another view too, and they span the arm's points
    (plane,) = by_gid["half-space"]
    lifted = _lift(ax, plane.get_paths()[0].vertices[:4], 0.1)
    ax.view_init(elev=60, azim=-20)
    fig.canvas.draw()
    np.testing.assert_allclose(plane.get_paths()[0].vertices[:4], _projected(ax, lifted), atol=1e-9)
    arms = np.vstack([np.array(line.get_data_3d()).T for line in ax.lines if line.get_gid() == "arm"])
    assert np.all(arms[:, :2].min(axis=0) > lifted[:, :2].min(axis=0))
    assert np.all(arms[:, :2].max(axis=0) < lifted[:, :2].max(axis=0))
    zlo = ax.get_zlim()[0]
    assert zlo <= 0.1  # the table is inside the axes
    assert plane.get_label() == "obstacle table (against all capsules)"
    # the box: six faces whose vertices are its eight corners
    (faces,) = by_gid["box"]
    drawn = np.vstack([p.vertices[:4] for p in faces.get_paths()])
    by_hand = np.array(
        [
            [0.5 + sx * 0.1, 0.35 + sy * 0.08, 0.25 + sz * 0.15]
            for sx in (-1, 1)
            for sy in (-1, 1)
            for sz in (-1, 1)
        ]
    )
    expect = _projected(ax, by_hand)
    assert len(faces.get_paths()) == 6
    assert all(np.min(np.linalg.norm(expect - d, axis=1)) < 1e-9 for d in drawn)
    assert all(np.min(np.linalg.norm(drawn - e, axis=1)) < 1e-9 for e in expect)  # every corner drawn
    # the capsules at the two frames: five closed lines each, projected from the capsules' wires
    caps = by_gid["capsules"]
    assert len(caps) == 2
    for coll, k in zip(caps, (0, pb.N), strict=True):
        segs = coll.get_segments()
        assert len(segs) == 5 * len(pb.capsules)
        for i, c in enumerate(pb.capsules):
            a, b = (np.asarray(pb.robot.point(p, panda_cell.theta[k]), float).ravel() for p in c.points)
            for j, wire in enumerate(drawing.capsule_wire(a, b, c.radius)):
                np.testing.assert_allclose(_segment_distance(wire, a, b), c.radius, atol=1e-12)
                np.testing.assert_allclose(segs[5 * i + j], _projected(ax, wire), atol=1e-9)
    plt.close(fig)


@pytest.mark.slow  # about 3 s: the GIF's frames are rendered
def test_animation_draws_the_table_too(panda_cell, tmp_path):
    anim = plot.animate(panda_cell, interval=20)
    ax = anim._fig.axes[0]
    assert [c.get_gid() for c in ax.collections if c.get_gid()] == ["box", "half-space"]
    zlo = ax.get_zlim()[0]
    assert zlo <= 0.1  # the table's plane is inside the axes
    anim.save(tmp_path / "cell.gif", writer="pillow", dpi=20)  # renders with the cell (small: quick)
    plt.close("all")


def test_plot_arm_in_3d_draws_capsule_and_ball_obstacles(panda_cell):
    bar = rr.CapsuleObstacle((0.2, -0.4, 0.3), (0.6, -0.3, 0.5), 0.04, links=("forearm",), name="bar")
    ball = rr.BallObstacle((0.0, 0.4, 0.8), 0.1, name="lamp")
    pb = panda_cell.problem.replace(obstacles=(bar, ball), state_penalty_weights=100.0)
    fig = plot.plot_arm(dataclasses.replace(panda_cell, problem=pb), frames=2)
    ax = fig.axes[0]
    fig.canvas.draw()
    (wire,) = [c for c in ax.collections if c.get_gid() == "capsule obstacle"]
    assert wire.get_label() == "obstacle bar (against forearm)"
    expect = drawing.capsule_wire(np.array(bar.a), np.array(bar.b), 0.04)
    assert len(wire.get_segments()) == 5
    for drawn, line in zip(wire.get_segments(), expect, strict=True):
        np.testing.assert_allclose(drawn, _projected(ax, line), atol=1e-9)
    assert "obstacle lamp (against all capsules)" in [c.get_label() for c in ax.collections]
    lims = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    for lo, hi in (
        (np.minimum(bar.a, bar.b) - 0.04, np.maximum(bar.a, bar.b) + 0.04),
        (ball.center - 0.1, ball.center + 0.1),
    ):
        assert np.all(lims[:, 0] <= lo) and np.all(lims[:, 1] >= hi)  # both inside the axes
    plt.close(fig)
