"""Spatial chains (DH), 3-D tasks and many degrees of redundancy."""

import numpy as np
import pytest
from conftest import fd_jacobian

import redres as rr


def test_standard_dh_of_a_planar_arm_equals_planararm():
    chain = rr.SerialChain.from_dh(a=[3.0, 2.5, 2.0], d=[0, 0, 0], alpha=[0, 0, 0])
    arm = rr.PlanarArm([3.0, 2.5, 2.0])
    for th in np.random.default_rng(0).uniform(-3, 3, (10, 3)):
        np.testing.assert_allclose(chain.forward_kinematics(th)[:2], arm.forward_kinematics(th), atol=1e-12)
        np.testing.assert_allclose(chain.point("joint3", th)[:2], arm.point("joint3", th), atol=1e-12)
        np.testing.assert_allclose(chain.jacobian(th)[:2], arm.jacobian(th), atol=1e-12)


def test_panda_kinematics():
    panda = rr.examples.panda()
    ready = np.array(rr.examples.PANDA_READY)
    # Franka's ready pose puts the flange at (0.307, 0, 0.590) m, pointing down
    np.testing.assert_allclose(panda.forward_kinematics(ready), [0.30689, 0.0, 0.59028], atol=1e-5)
    np.testing.assert_allclose(panda.transform(ready)[:3, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(panda.forward_kinematics(np.zeros(7)), [0.088, 0.0, 0.926], atol=1e-12)
    th = np.random.default_rng(1).uniform(-1, 1, 7)
    np.testing.assert_allclose(panda.jacobian(th), fd_jacobian(panda.forward_kinematics, th), atol=1e-7)


def test_circle_in_a_tilted_plane():
    n = np.array([1.0, 1.0, 1.0]) / np.sqrt(3)
    c = rr.Circle(center=(0.1, 0.2, 0.3), radius=0.5, normal=n, period=2.0)
    x = c.position(np.linspace(0, 2, 33))
    np.testing.assert_allclose(np.linalg.norm(x - [0.1, 0.2, 0.3], axis=1), 0.5, atol=1e-12)
    np.testing.assert_allclose((x - [0.1, 0.2, 0.3]) @ n, 0.0, atol=1e-12)
    np.testing.assert_allclose(np.cross(x[0] - c.center, c.velocity(0.0)) @ n > 0, True)  # counter-clockwise
    with pytest.raises(rr.InvalidProblemError, match="normal is only"):
        rr.Circle((0, 0), 1.0, normal=(0, 0, 1))


@pytest.fixture(scope="module")
def panda_con():
    return rr.examples.panda_problem(True)


@pytest.fixture(scope="module")
def panda_direct(panda_con):
    return rr.solve_direct(panda_con)


@pytest.mark.slow
def test_panda_solves_with_both_solvers(panda_con, panda_direct):
    lbfgs = rr.solve_indirect(panda_con, "lbfgs")
    assert panda_direct.converged and lbfgs.converged
    assert abs(lbfgs.cost - panda_direct.cost) / panda_direct.cost < 1e-3
    assert max(panda_direct.violations().values()) < 1e-3  # the penalties hold the limits
    assert panda_direct.tracking_error < 1e-5 and panda_direct.periodicity_error < 1e-2


def test_panda_manifold_poses_reach_the_start(panda_con):
    M = rr.SelfMotionManifold(panda_con)
    # joint 7 turns the flange about its own axis, on which the task point lies: it moves no task
    # point, so the chart leaves it out (n − m = 4, three directions searched)
    assert M.kind == "numeric" and M.idle == (6,) and M.dim == 3
    x0 = panda_con.task.position(0.0)
    for a in np.random.default_rng(2).uniform(-0.6, 0.6, (8, 3)):
        assert np.linalg.norm(panda_con.robot.forward_kinematics(M.theta(a)) - x0) < 1e-10


@pytest.mark.slow
def test_a_twenty_link_planar_arm_solves_directly():
    p = rr.examples.planar_problem(20, N=30)
    sol = rr.solve_direct(p)
    assert sol.converged and sol.theta.shape == (31, 20)
    assert sol.periodicity_error < 1e-2 and sol.tracking_error < 1e-5  # measured 4.2e-6 at N = 30


def test_segment_obstacle_is_the_distance_to_the_link():
    arm = rr.PlanarArm([3.0, 2.5, 2.0])
    ob = rr.SegmentObstacle(center=(1.0, 1.0), radius=0.5, points=("joint2", "joint3"))
    import casadi as ca

    th = ca.SX.sym("th", 3)
    r = ca.Function("r", [th], [ob.residual(arm, th)])
    for q in np.random.default_rng(3).uniform(-3, 3, (20, 3)):
        a, b = arm.point("joint2", q), arm.point("joint3", q)
        s = np.clip((np.array([1.0, 1.0]) - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        dist = np.linalg.norm(a + s * (b - a) - [1.0, 1.0])
        assert float(r(q)) == pytest.approx(0.25 - dist**2, abs=1e-12)
    # a ball on the middle of link 2: the segment sees it, the points at its ends do not
    q = np.array([0.0, 0.0, 0.0])  # link 2 from (3, 0) to (5.5, 0)
    mid = rr.SegmentObstacle(center=(4.25, 0.2), radius=0.3, points=("joint2", "joint3"))
    end = rr.SphereObstacle(center=(4.25, 0.2), radius=0.3, point="joint3")
    assert float(ca.Function("f", [th], [mid.residual(arm, th)])(q)) > 0
    assert float(ca.Function("f", [th], [end.residual(arm, th)])(q)) < 0


@pytest.mark.slow
def test_hard_segment_obstacle_holds_on_the_fine_grid():
    seg = rr.SegmentObstacle((4.3, -3.0), np.sqrt(2.0), points=("joint2", "joint3"), name="r7 on link 2")
    p = rr.examples.paper_problem(True, obstacles=(seg,), N=50)
    hard = rr.solve_direct(p, constraints="hard")
    assert hard.converged and hard.violations()["r7 on link 2"] <= 1e-6


def test_urdf_of_the_dh_chain_gives_the_same_kinematics():
    from pathlib import Path

    data = Path(__file__).parent / "data" / "panda_dh.urdf"
    dh = rr.examples.panda()
    fresh = dh.to_urdf(Path(__file__).parent / "data" / ".fresh.urdf", name="panda_dh")
    try:
        assert fresh.read_text() == data.read_text()  # the committed file is what to_urdf writes
    finally:
        fresh.unlink()
    urdf = rr.SerialChain.from_urdf(data, [f"joint{i}" for i in range(1, 8)], "ee")
    np.testing.assert_allclose(urdf.joint_limits, dh.joint_limits)
    np.testing.assert_allclose(urdf.velocity_limits, dh.velocity_limits)
    for th in np.random.default_rng(4).uniform(-2.5, 2.5, (10, 7)):
        np.testing.assert_allclose(urdf.forward_kinematics(th), dh.forward_kinematics(th), atol=1e-9)
        np.testing.assert_allclose(urdf.jacobian(th), dh.jacobian(th), atol=1e-9)
        for i in range(1, 8):
            np.testing.assert_allclose(urdf.point(f"joint{i}", th), dh.point(f"joint{i}", th), atol=1e-9)
    with pytest.raises(rr.InvalidProblemError, match="no joint"):
        rr.SerialChain.from_urdf(data, ["elbow"], "ee")


@pytest.mark.slow
def test_position_and_orientation_task_on_the_panda():
    p = rr.examples.panda_pose_problem(True, N=25)
    assert p.m == 6 and p.n - p.m == 1
    direct = rr.solve_direct(p)
    lbfgs = rr.solve_indirect(p, "lbfgs")
    assert direct.converged and lbfgs.converged
    assert abs(lbfgs.cost - direct.cost) / direct.cost < 1e-3
    assert direct.tracking_error < 1e-5  # position [m] and orientation [rad] together
    R0 = p.robot.rotation(direct.theta[0])
    assert max(np.linalg.norm(p.robot.rotation(q) - R0) for q in direct.theta) < 1e-5  # the flange stays down
    # the geometric Jacobian: its angular rows map joint rates to the flange's angular velocity
    q, dq, h = direct.theta[5], direct.theta_dot[5], 1e-6
    Jw = p.task_jacobian(q)[3:]
    W = (p.robot.rotation(q + h * dq) - p.robot.rotation(q - h * dq)) / (2 * h) @ p.robot.rotation(q).T
    np.testing.assert_allclose(Jw @ dq, [W[2, 1], W[0, 2], W[1, 0]], atol=1e-6)
    # one degree of redundancy: Γ is a set of closed curves; every traced pose holds the pose exactly
    M = rr.SelfMotionManifold(p, samples=16)
    assert M.dim == 1 and len(M.components) >= 1
    for c in M.components:
        for th in c.poses[:: max(1, len(c.poses) // 5)]:
            assert np.linalg.norm(p.task_error(th, 0.0)) < 1e-10


def test_pose_task_needs_a_spatial_robot_with_an_orientation(paper_con):
    circle = rr.Circle((0.3, 0.0, 0.5), 0.1)
    with pytest.raises(rr.InvalidProblemError, match="3-D position task"):
        rr.PoseTask(paper_con.task, np.eye(3))
    with pytest.raises(rr.InvalidProblemError, match="rotation matrix"):
        rr.PoseTask(circle, 2 * np.eye(3))
    arm = rr.SerialChain.from_dh(a=[0.3, 0.3, 0.2], d=[0, 0, 0], alpha=[0, 0, 0])
    with pytest.raises(rr.InvalidProblemError, match="redundant"):
        rr.Problem(arm, rr.PoseTask(circle, np.eye(3)), theta0=[0, 0, 0], pose_tolerance=10)


@pytest.mark.slow
def test_a_ten_link_planar_arm_runs_through_every_solver():
    p = rr.examples.planar_problem(10, N=20)
    direct = rr.solve_direct(p)
    sols = [
        rr.solve_indirect(p, m, max_iter=m_iter)
        for m, m_iter in (("paper", 30), ("armijo", 30), ("lbfgs", 500))
    ]
    assert direct.converged and sols[-1].converged
    assert abs(sols[-1].cost - direct.cost) / direct.cost < 1e-3
    for s in sols[:2]:
        assert np.all(np.diff(s.history["cost"]) <= 1e-12) and s.cost < s.history["cost"][0]
    res = rr.search_initial_pose(p, "ep", evaluations=4, progress=False)
    assert res.alpha.shape == (8,) and np.isfinite(res.best.cost)
