"""The cylinder obstacle: its signed distance from a capsule against dense sampling of the exact
point–cylinder distance, its derivatives against finite differences (finite at degenerate
configurations), and the obstacle in a problem, a solve and a figure."""

import matplotlib

matplotlib.use("Agg")

import casadi as ca
import matplotlib.pyplot as plt
import numpy as np
import pytest

import redres as rr
from redres import plot
from redres.model.world.cylinder import segment_cylinder_distance

TOL = 1e-9  # against the sampling + zoom reference (the reference's own error is ~1e-12)


def point_distance(P, c, u, R, h):
    """The exact signed distance of points P (k, 3) from the cylinder, by hand: the nearest point
    of the rectangle [0, R] × [−h, h] in each point's meridian plane (outside), the nearest wall
    or cap (inside)."""
    w = P - c
    z = w @ u
    rho = np.linalg.norm(w - np.outer(z, u), axis=1)
    outside = (rho > R) | (np.abs(z) > h)
    d_out = np.hypot(rho - np.minimum(rho, R), z - np.clip(z, -h, h))
    return np.where(outside, d_out, -np.minimum(R - rho, h - np.abs(z)))


def sampled(a, b, c, u, R, h, levels=3, k=4001):
    """min over the segment of the point distance: a grid, then zoom twice around its best."""
    lo, hi = 0.0, 1.0
    for _ in range(levels):
        s = np.linspace(lo, hi, k)
        f = point_distance(a + s[:, None] * (b - a), c, u, R, h)
        i = int(np.argmin(f))
        best = float(f[i])
        lo, hi = s[max(i - 1, 0)], s[min(i + 1, k - 1)]
    return best


def configurations(count, seed=0):
    """Random cylinders and segments, among them zero-length segments, segments along the axis,
    through the center, crossing the rim, lying on a cap and beside the side wall."""
    rng = np.random.default_rng(seed)
    for i in range(count):
        c = rng.normal(size=3) * 0.3
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        R, h = rng.uniform(0.05, 0.5), rng.uniform(0.0, 0.6)
        a = c + rng.normal(size=3) * 0.8
        b = a + rng.normal(size=3) * rng.choice([0.05, 0.3, 1.0])
        kind = i % 6
        if kind == 1:
            b = a.copy()
        elif kind == 2:
            b = a + u * rng.normal()  # parallel to the axis
        elif kind == 3:
            a, b = c - u * 2 * (h + 0.1), c + u * 2 * (h + 0.1)  # along the axis, through the center
        elif kind == 4:
            w = np.cross(u, rng.normal(size=3))
            w /= np.linalg.norm(w)
            a = c + u * (h + 0.02) + w * (R + 0.3)  # over a cap, crossing the rim
            b = a - w * 0.6 + rng.normal(size=3) * 0.01
        elif kind == 5:
            w = np.cross(u, rng.normal(size=3))
            w /= np.linalg.norm(w)
            a = c + w * (R + 0.05) - u * h
            b = a + u * 2 * h  # beside the side wall, parallel to it
        yield a, b, c, u, R, h


def test_the_distance_is_the_minimum_of_the_exact_point_distance_along_the_segment():
    worst = 0.0
    for a, b, c, u, R, h in configurations(240):
        got = segment_cylinder_distance(a, b, c, u, R, h)
        want = sampled(a, b, c, u, R, h)
        assert got >= want - TOL  # never below: the value is the distance of a point of the segment
        worst = max(worst, abs(got - want))
    assert worst <= TOL


def test_the_capsule_distance_subtracts_the_radius_and_is_exact_in_closed_form_cases():
    cyl = rr.CylinderObstacle((0.0, 0.0, 0.0), (0.0, 0.0, 2.0), 0.1, 0.4)
    assert np.allclose(cyl.axis, [0, 0, 1])
    # beside the wall: the distance of the core from the axis minus both radii
    assert cyl.distance([0.5, 0, -0.1], [0.5, 0, 0.1], 0.05) == pytest.approx(0.5 - 0.1 - 0.05, abs=1e-12)
    # over a cap: the height above it
    assert cyl.distance([0.0, 0.0, 0.5], [0.05, 0.0, 0.5], 0.0) == pytest.approx(0.3, abs=1e-12)
    # diagonal from the rim (0.1, 0, 0.2): a point at (0.4, 0, 0.6) is 0.5 away
    assert cyl.distance([0.4, 0.0, 0.6], [0.4, 0.0, 0.6], 0.0) == pytest.approx(0.5, abs=1e-12)
    # a core through the center, along a diameter: minus the depth of the center (the radius)
    assert cyl.distance([-1.0, 0, 0], [1.0, 0, 0], 0.02) == pytest.approx(-0.1 - 0.02, abs=1e-9)


def _gradients(a, b, c, u, R, h):
    """The symbolic distance in the segment's ends: its value, gradient and Hessian Functions."""
    x = ca.SX.sym("x", 6)
    d = segment_cylinder_distance(x[:3], x[3:], c, u, R, h)
    return ca.Function("d", [x], [d, ca.gradient(d, x), ca.hessian(d, x)[0]])


@pytest.mark.parametrize("seed", range(4))
def test_the_gradient_is_the_finite_difference_one_where_the_distance_is_smooth(seed):
    rng = np.random.default_rng(seed)
    c, u, R, h = np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.1, 0.2
    f = None
    for a, b in [
        (np.array([0.5, 0.3, -0.4]), np.array([-0.2, 0.6, 0.5])),  # clear, the closest point inside it
        (np.array([0.3, 0.0, 0.5]), np.array([0.0, 0.3, 0.6])),  # over a cap, near the rim
        (np.array([0.4, -0.3, 0.1]), np.array([0.35, 0.4, 0.05])),  # beside the wall
    ]:
        a, b = a + rng.normal(size=3) * 0.02, b + rng.normal(size=3) * 0.02
        f = f or _gradients(a, b, c, u, R, h)
        x = np.concatenate([a, b])
        _, grad, hess = (np.array(v, float) for v in f(x))
        step = 1e-6
        fd = np.array(
            [(float(f(x + step * e)[0]) - float(f(x - step * e)[0])) / (2 * step) for e in np.eye(6)]
        )
        np.testing.assert_allclose(grad.ravel(), fd, atol=1e-6)
        assert np.linalg.norm(grad[:3]) <= 1 + 1e-9 and np.linalg.norm(grad[3:]) <= 1 + 1e-9
        fdh = np.array(
            [
                (np.array(f(x + step * e)[1]) - np.array(f(x - step * e)[1])).ravel() / (2 * step)
                for e in np.eye(6)
            ]
        )
        np.testing.assert_allclose(hess, fdh, atol=1e-4 * max(1.0, np.abs(fdh).max()))


def test_the_derivatives_are_finite_at_degenerate_configurations():
    c, u, R, h = np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.1, 0.2
    f = _gradients(np.zeros(3), np.ones(3), c, u, R, h)
    cases = [
        ([0, 0, -1], [0, 0, 1]),  # along the axis, through the center
        ([0, 0, 0.5], [0, 0, 0.5]),  # a point on the axis above a cap
        ([0.1, 0, 0.2], [0.1, 0, 0.2]),  # a point on the rim
        ([0.1, -1, 0.2], [0.1, 1, 0.2]),  # a segment touching the rim
        ([0.2, 0, -0.2], [0.2, 0, 0.2]),  # parallel to the wall, as long as the cylinder
        ([-1, 0, 0], [1, 0, 0]),  # a diameter through the center
        ([0, 0, 0], [0, 0, 0]),  # the center
    ]
    for a, b in cases:
        for v in f(np.concatenate([a, b])):
            assert np.all(np.isfinite(np.array(v, float))), (a, b)


def _panda_with_column():
    """The Panda's circle (N = 8) with a bar across its upper arm's path, against that capsule only
    (the motion without it passes 5 cm into it)."""
    base = rr.examples.panda_problem(N=8)
    caps = (
        rr.Capsule("upper_arm", ("joint2", "joint3"), 0.07),
        rr.Capsule("forearm", ("joint4", "joint5"), 0.065),
        rr.Capsule("hand", ("joint7", "ee"), 0.05),
    )
    bar = rr.CylinderObstacle(
        (-0.157, 0.121, 0.312), (1.0, 0.0, 0.0), 0.05, 0.3, links=("upper_arm",), name="bar"
    )
    return base.replace(
        obstacles=(bar,), obstacle_penalty="depth", state_penalty_weights=100.0, capsules=caps,
        self_collision=False,
    )  # fmt: skip


def test_a_problem_with_a_cylinder_measures_each_capsule_it_applies_to():
    pb = _panda_with_column()
    assert pb.state_constraint_names[-1] == "bar"  # one pair: the upper arm
    bar = pb.obstacles[0]
    depth = float(bar.penetration(pb.robot, pb.theta0, pb.capsules))
    a, b = (np.asarray(pb.robot.point(p, pb.theta0), float).ravel() for p in ("joint2", "joint3"))
    by_hand = 0.07 - sampled(a, b, np.asarray(bar.center), np.asarray(bar.axis), 0.05, 0.15)
    assert depth == pytest.approx(by_hand, abs=TOL)


@pytest.mark.slow  # two 7-dof direct solves
def test_the_solve_keeps_the_arm_out_of_the_cylinder():
    pb = _panda_with_column()
    bar = pb.obstacles[0]
    free = rr.solve_direct(pb.replace(obstacles=(), state_penalty_weights=100.0))
    depth = lambda sol: max(float(bar.penetration(pb.robot, th, pb.capsules)) for th in sol.theta)
    assert depth(free) > 0.04  # without it the upper arm passes through the bar
    sol = rr.solve_direct(pb)
    assert sol.converged and sol.verdict["bar"].passed and depth(sol) < 1e-3
    assert sol.cost > free.cost


def test_the_cylinder_is_drawn_by_its_faces_on_its_surface():
    pb = _panda_with_column()
    ob = pb.obstacles[0]
    drawing = ob.drawing(3)
    assert drawing.kind == "cylinder" and len(drawing.faces) == 2 + 24
    for face in drawing.faces:  # every vertex on the surface: on a cap's rim
        assert np.allclose(
            point_distance(face, ob.center, ob.axis, ob.radius, ob.length / 2), 0.0, atol=1e-12
        )
    zeros = np.zeros((0, 0))
    sol = rr.Solution(
        t=pb.t, theta=np.tile(pb.theta0, (pb.N + 1, 1)), penalty_state=zeros, u=zeros, v=zeros, cost=0.0,
        cost_terms={}, converged=True, status="", message="", solver="test", problem=pb,
    )  # fmt: skip
    ax = plot.plot_arm(sol, frames=2).axes[0]
    (art,) = [c for c in ax.collections if c.get_gid() == "cylinder"]
    assert art.get_label() == "obstacle bar (against upper_arm)"
    assert len(art.get_paths()) == 26
    plt.close("all")


def test_a_cylinder_is_refused_in_the_plane_and_checked():
    with pytest.raises(rr.InvalidProblemError, match="3-D"):
        rr.CylinderObstacle((0.0, 0.0), (0.0, 1.0), 0.1, 0.2)
    with pytest.raises(rr.InvalidProblemError, match="axis must be nonzero"):
        rr.CylinderObstacle((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.1, 0.2)
    with pytest.raises(rr.InvalidProblemError, match="radius"):
        rr.CylinderObstacle((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), -0.1, 0.2)
