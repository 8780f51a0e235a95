"""Singular configurations and workspaces: clear errors and warnings, never a silent NaN."""

import numpy as np
import pytest

import redres as rr


@pytest.fixture(scope="module")
def stretched():
    """A 3-link arm starting fully stretched (det JJᵀ = 0) on a circle through that point."""
    arm = rr.PlanarArm([1.0, 1.0, 1.0])
    return rr.Problem(arm, rr.Circle(center=(2.0, 0.0), radius=1.0), theta0=[0.0, 0.0, 0.0], N=50)


def test_a_task_outside_the_workspace_is_refused_with_its_first_time():
    arm = rr.PlanarArm([1.0, 1.0, 1.0])
    with pytest.raises(rr.InvalidProblemError, match=r"leaves the workspace at t = 0\.288"):
        rr.Problem(
            arm,
            rr.Circle(center=(2.6, 0.0), radius=1.0, start_angle=np.pi),
            theta0=[1.0, -2.0, 1.0],
            pose_tolerance=10.0,
        )
    inner = rr.PlanarArm([1.0, 3.0, 1.0])  # cannot reach within 1 of its base
    with pytest.raises(rr.InvalidProblemError, match="reaches \\[1, 5\\]"):
        rr.Problem(
            inner, rr.Circle(center=(1.5, 0.0), radius=1.0), theta0=[0.0, 0.0, 0.0], pose_tolerance=10.0
        )


def test_a_path_that_leaves_a_spatial_arms_reach_is_refused_when_the_problem_is_made():
    # the Panda's links add up to 1.0897 m from its first joint (it reaches 0.95 m): a line that
    # starts within reach and runs 1.5 m out is refused at once, not after a long solve
    arm = rr.examples.robot("panda")
    center = arm.point("joint1", np.zeros(7))
    chain = [arm.point(p, np.zeros(7)) for p in [*(f"joint{i}" for i in range(1, 8)), arm.end_effector]]
    reach = float(np.linalg.norm(np.diff(chain, axis=0), axis=1).sum())
    assert reach == pytest.approx(1.0897, abs=1e-4)
    K = 100
    points = np.column_stack([np.linspace(0.4, 1.9, K), np.zeros(K), np.full(K, 0.4)])
    path = rr.PathTask.from_waypoints(points, period=15.0, closed=False)
    with pytest.raises(rr.InvalidProblemError, match="leaves the workspace at t = ") as info:
        rr.Problem(arm, path, tf=15.0, boundary="natural")
    t = float(str(info.value).split("t = ")[1].split(" s")[0])
    x = path.position(np.array([t]))[0]
    assert np.linalg.norm(x - center) == pytest.approx(reach, abs=2e-3)  # the first sample past it
    assert "the arm reaches at most 1.08966 (the sum of its links' lengths)" in str(info.value)
    # the same line kept within reach is a problem
    near = rr.PathTask.from_waypoints(points[:40], period=6.0, closed=False)
    assert rr.Problem(arm, near, tf=6.0, boundary="natural").N > 0


def test_a_singular_start_raises_a_singularity_error_naming_the_time(stretched):
    for solve in (lambda p: rr.solve_indirect(p, "lbfgs"), rr.solve_direct):
        with pytest.raises(rr.SingularityError, match=r"not finite from t = 0\.02 s") as info:
            solve(stretched)
        assert info.value.time == pytest.approx(0.02)


def test_damping_keeps_the_motion_finite_and_warns_where_it_is_singular(stretched):
    with pytest.warns(rr.SingularityWarning, match=r"at t = 0 s"):
        sol = rr.solve_direct(stretched.replace(damping=0.1))
    assert sol.converged and np.all(np.isfinite(sol.theta)) and np.isfinite(sol.cost)
    assert sol.tracking_error > 1e-3  # the price of damping near the singularity


def test_pose_cost_is_guarded_at_a_singularity(stretched):
    p = float(stretched.pose_cost(np.zeros(3)))
    assert np.isfinite(p) and p == pytest.approx(1e6)


@pytest.mark.parametrize(
    ("lengths", "center", "radius", "angle"),
    [
        ([1.0, 1.0, 0.5], (2.375, -1.7516230804060213e-46), 0.125, 1.401298464324817e-45),
        ([1.0, 1.0, 1.0], (2.5000152587114526, -0.0039062102636914157), 0.5, 0.0078125),
    ],
)
def test_a_start_at_a_singularity_is_a_singularity_error_from_every_solver(lengths, center, radius, angle):
    # the arm stretched at t0 on a circle that touches its reach (found by the property test):
    # the pseudoinverse motion's cost overflows there; every solver says singularity (before:
    # an overflow RuntimeWarning in L-BFGS, "a term of the cost overflows" from the direct solve)
    n = 3
    pb = rr.Problem(
        rr.PlanarArm(lengths),
        rr.Circle(np.array(center), radius, start_angle=angle),
        theta0=np.array([0.0, 0.0, 6.15e-148]),
        N=12,
        joint_limits=(-2.0 * np.ones(n), 2.0 * np.ones(n)),
        velocity_limits=(-4.0 * np.ones(n), 4.0 * np.ones(n)),
    )
    for solve in (lambda: rr.solve_indirect(pb, "lbfgs", max_iter=300), lambda: rr.solve_direct(pb)):
        with pytest.raises(rr.SingularityError, match="singular"):
            solve()
