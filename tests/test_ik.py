"""Inverse kinematics (redres.model.ik): reachable points and poses, clear failures, start poses
on Γ(x(t₀))."""

import casadi as ca
import numpy as np
import pytest

import redres as rr
from redres.model.ik import inverse_kinematics, start_pose

PAPER_LIMITS = (-np.array([1.7, 2.1, 2.1]), np.array([1.7, 2.1, 2.1]))
PANDA_READY = np.array(rr.examples.PANDA_READY)


@pytest.fixture(scope="module")
def arm():
    """The paper's planar 3R arm with its joint limits (reach 7.5)."""
    return rr.PlanarArm([3.0, 2.5, 2.0], joint_limits=PAPER_LIMITS)


@pytest.fixture(scope="module")
def ur5():
    """A UR5 from its DH parameters, joints limited to ±2π as on the real arm."""
    pi = np.pi
    return rr.SerialChain.from_dh(
        a=[0, -0.425, -0.39225, 0, 0, 0],
        d=[0.089159, 0, 0, 0.10915, 0.09465, 0.0823],
        alpha=[pi / 2, 0, 0, pi / 2, -pi / 2, 0],
        joint_limits=(-2 * pi * np.ones(6), 2 * pi * np.ones(6)),
        name="UR5",
    )


def obstacle_values(robot, obstacles, theta):
    th = ca.SX.sym("theta", robot.n)
    return np.array([float(ca.Function("r", [th], [ob.residual(robot, th)])(theta)) for ob in obstacles])


def within(theta, limits):
    return bool(np.all(theta >= limits[0]) and np.all(theta <= limits[1]))


# -- inverse_kinematics ---------------------------------------------------------------------------
@pytest.mark.parametrize("point", [(4.0, 0.0), (2.0, 3.0), (0.0, -6.0), (7.4, 0.1), (-1.0, 0.5)])
def test_planar_reachable_points(arm, point):
    result = inverse_kinematics(arm, point)
    assert result.residual < 1e-10
    assert np.linalg.norm(arm.forward_kinematics(result.theta) - point) < 1e-10
    assert within(result.theta, PAPER_LIMITS)
    assert result.starts == 32 and result.best.feasible
    # best first: the feasible candidates by distance to the reference (the box midpoint, zeros)
    dist = [c.distance for c in result.feasible]
    assert dist == sorted(dist) and result.best.distance == pytest.approx(np.linalg.norm(result.theta))


def test_the_pose_nearest_to_the_seed(arm):
    known = np.array([-1.0214, 1.2467, 1.3471])  # near a pose on (4, 0)
    seed = known + np.array([0.05, -0.05, 0.05])
    result = inverse_kinematics(arm, (4.0, 0.0), guess=seed)
    assert result.residual < 1e-10
    assert np.linalg.norm(result.theta - known) < 0.1
    assert result.best.distance <= min(c.distance for c in result.feasible)
    assert any(np.array_equal(c.start, seed) for c in result.candidates)  # the given seed is tried


def test_out_of_reach_reports_the_residual_and_the_reach(arm):
    with pytest.raises(rr.PoseError) as info:
        inverse_kinematics(arm, (8.0, 0.0))
    err = info.value
    # the nearest the arm gets is its outer circle: residual 8 − 7.5
    assert err.distance == pytest.approx(0.5, abs=1e-6)
    assert err.tolerance == 1e-10
    msg = str(err)
    assert "smallest residual is 0.5" in msg and "[8, 0]" in msg and "arm reaches [0, 7.5]" in msg
    assert len(err.result.candidates) == 32 and not any(c.reached for c in err.result.candidates)


def test_reachable_only_outside_the_joint_limits(arm):
    # folding the arm back onto (0.5, 0) needs |θ2| ≈ 2.215 rad > 2.1
    with pytest.raises(rr.PoseError) as info:
        inverse_kinematics(arm, (0.5, 0.0))
    msg = str(info.value)
    assert "reachable only outside the limits" in msg and "joint_limits=False" in msg
    assert "joint2 at 2.2" in msg  # by Robot.joint_names
    assert info.value.distance > 0.1  # the smallest residual within the limits
    free = inverse_kinematics(arm, (0.5, 0.0), joint_limits=False)
    assert free.residual < 1e-10 and abs(free.theta[1]) > 2.1


def test_joint_limits_as_a_pair(arm):
    tight = (-np.ones(3), np.ones(3))
    result = inverse_kinematics(arm, (6.0, 1.0), joint_limits=tight)
    assert result.residual < 1e-10 and within(result.theta, tight)


def test_panda_position_and_orientation_from_a_random_seed():
    panda = rr.examples.panda()
    T = panda.transform(PANDA_READY)
    seed = np.random.default_rng(3).uniform(*panda.joint_limits)
    result = inverse_kinematics(panda, T[:3, 3], T[:3, :3], guess=seed)
    assert result.residual < 1e-10
    assert within(result.theta, panda.joint_limits)
    T_found = panda.transform(result.theta)
    assert np.linalg.norm(T_found[:3, 3] - T[:3, 3]) < 1e-10
    assert np.abs(T_found[:3, :3] - T[:3, :3]).max() < 1e-9
    assert len(result.feasible) >= 2


def test_ur5_pose(ur5):
    q = np.array([0.4, -1.1, 1.3, -0.6, 0.9, 0.3])
    T = ur5.transform(q)
    result = inverse_kinematics(ur5, T[:3, 3], T[:3, :3])
    assert result.residual < 1e-10
    assert np.abs(ur5.transform(result.theta) - T).max() < 1e-9
    # a 6-dof arm has isolated solutions (up to 8): several distinct ones, modulo 2π
    wrapped = {tuple(np.round((c.theta + np.pi) % (2 * np.pi) - np.pi, 6)) for c in result.feasible}
    assert len(wrapped) >= 2


def test_orientation_half_a_turn_away(ur5):
    # R_d Rᵀ a rotation by π: ½ vee(R_d Rᵀ − R R_dᵀ) vanishes there, the rotation vector does not
    q = np.array([0.3, -1.2, 1.0, -0.5, 0.8, 0.2])
    T = ur5.transform(q)
    Rd = T[:3, :3] @ np.diag([-1.0, -1.0, 1.0])
    result = inverse_kinematics(ur5, T[:3, 3], Rd, guess=q, starts=1)
    assert result.residual < 1e-10
    assert np.abs(ur5.rotation(result.theta) - Rd).max() < 1e-9
    assert result.best.iterations > 0


def test_a_pose_out_of_reach_of_the_ur5(ur5):
    with pytest.raises(rr.PoseError, match="no pose reaches position") as info:
        inverse_kinematics(ur5, (1.5, 0.0, 0.3), np.eye(3), starts=8)
    assert info.value.distance > 0.5  # the UR5 reaches about 0.95 m


def test_obstacles_are_respected(arm):
    free = inverse_kinematics(arm, (4.0, 0.0))
    elbow = arm.point("joint3", free.theta)
    ob = rr.SphereObstacle(center=elbow + np.array([0.1, 0.1]), radius=0.5, point="joint3", name="post")
    result = inverse_kinematics(arm, (4.0, 0.0), obstacles=[ob])
    assert result.residual < 1e-10 and within(result.theta, PAPER_LIMITS)
    assert obstacle_values(arm, [ob], result.theta).max() <= 0 and result.best.clear
    # from the pose in the obstacle, null-space steps move the elbow out
    moved = inverse_kinematics(arm, (4.0, 0.0), guess=free.theta, obstacles=[ob], starts=1)
    assert obstacle_values(arm, [ob], free.theta).max() > 0
    assert moved.residual < 1e-10 and obstacle_values(arm, [ob], moved.theta).max() <= 0
    assert np.linalg.norm(arm.point("joint3", moved.theta) - ob.center) >= 0.5


def test_a_point_inside_an_obstacle(arm):
    ob = rr.SphereObstacle(center=(4.0, 0.0), radius=0.3, point="ee", name="blocker")
    with pytest.raises(rr.PoseError, match=r"hits an obstacle.*blocker with r = 0\.09") as info:
        inverse_kinematics(arm, (4.0, 0.0), obstacles=[ob])
    # the same row at every pose: named, with what to do (not "more starts")
    assert "blocker is violated at every one of the" in str(info.value)
    assert "it blocks the task's start; move it or the path" in str(info.value)


def test_a_self_collision_pair_in_the_way_at_every_pose_is_named_with_the_fix():
    # the UR10's fitted base and upper-arm capsules overlap at every pose that reaches this point
    # with the tool down (by 23-39 mm), where its meshes are apart: no start helps; the way out
    # (leave the pair out) is named
    ur10 = rr.examples.robot("ur10", collision="mesh")
    task = rr.AxisTask(
        rr.Circle((0.6, 0.2, 0.3), 0.1, normal=(0, 0, 1)), axis=(0, 0, 1), direction=(0, 0, -1)
    )
    with pytest.warns(rr.StaticContactWarning):
        problem = rr.Problem(
            ur10, task, tf=4.0, obstacles=(rr.HalfSpaceObstacle((0, 0, 1), 0.0, name="table"),)
        )
    with pytest.raises(rr.PoseError) as info:
        start_pose(problem, near=np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0]))
    text = str(info.value)
    assert "self_collision capsules base_link-upper_arm_link is violated at every one of the" in text
    assert "srdf=" in text and "self_collision=" in text and "more starts" not in text
    # leaving that pair out, as the message says, finds a start
    kept = [
        tuple(name.removeprefix("capsules ").split("-"))
        for name in problem.obstacle_pairs[-1]
        if name != "capsules base_link-upper_arm_link"
    ]
    q0 = start_pose(
        problem.replace(self_collision=kept), near=np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])
    )
    assert np.linalg.norm(problem.task_error(q0, problem.t0)[:3]) < 1e-6


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        (((4.0, 0.0, 0.0),), {}, "position must have length 2"),
        (((4.0, 0.0), np.eye(3)), {}, "needs a robot with an end-effector orientation"),
        (((4.0, 0.0),), {"starts": 0}, "starts must be an integer >= 1"),
        (((4.0, 0.0),), {"guess": [0.0, 1.0]}, "guess must have length 3"),
        (((4.0, 0.0),), {"tol": 0.0}, "tol must be > 0"),
    ],
)
def test_invalid_arguments(arm, args, kwargs, match):
    with pytest.raises(rr.InvalidProblemError, match=match):
        inverse_kinematics(arm, *args, **kwargs)


def test_orientation_must_be_a_rotation():
    panda = rr.examples.panda()
    with pytest.raises(rr.InvalidProblemError, match="must be a rotation matrix"):
        inverse_kinematics(panda, (0.3, 0.0, 0.5), 1.01 * np.eye(3))


# -- start_pose -----------------------------------------------------------------------------------
def nullspace_gradient(problem, theta, near):
    J = problem.task_jacobian(theta)
    v = theta - near
    return np.linalg.norm(v - J.T @ np.linalg.lstsq(J.T, v, rcond=None)[0])


def test_start_pose_paper(paper_con):
    near = np.zeros(3)
    pose = start_pose(paper_con, near=near)
    assert np.linalg.norm(paper_con.task_error(pose, paper_con.t0)) < 1e-10
    np.testing.assert_allclose(paper_con.start_pose(pose), pose, atol=1e-12)
    assert np.linalg.norm(pose - near) <= np.linalg.norm(paper_con.theta0 - near) + 1e-12
    assert within(pose, paper_con.joint_limits)
    assert obstacle_values(paper_con.robot, paper_con.obstacles, pose).max() <= 0
    # an interior local minimum of ‖θ − near‖ on Γ: the gradient has no null-space part
    assert nullspace_gradient(paper_con, pose, near) < 1e-6
    solution = rr.solve_direct(paper_con, theta0=pose)
    assert solution.converged


def test_start_pose_without_a_default_theta0(paper_free):
    problem = rr.examples.paper_problem(constraints=False, theta0=None)
    pose = start_pose(problem)  # near: the joint-limit midpoint, zeros
    with_default = start_pose(paper_free, near=np.zeros(3))
    assert np.linalg.norm(problem.task_error(pose, 0.0)) < 1e-10
    assert np.linalg.norm(pose) == pytest.approx(np.linalg.norm(with_default), abs=1e-8)
    assert rr.solve_direct(problem, theta0=pose).converged


def test_start_pose_panda():
    problem = rr.examples.panda_problem(N=10)
    near = PANDA_READY + 0.3
    pose = start_pose(problem, near=near)
    assert np.linalg.norm(problem.task_error(pose, 0.0)) < 1e-10
    problem.start_pose(pose)
    assert np.linalg.norm(pose - near) <= np.linalg.norm(problem.theta0 - near)
    assert within(pose, problem.joint_limits)
    assert obstacle_values(problem.robot, problem.obstacles, pose).max() <= 0
    assert nullspace_gradient(problem, pose, near) < 1e-6


@pytest.mark.slow
def test_start_pose_panda_solves():
    problem = rr.examples.panda_problem(N=10)
    pose = start_pose(problem, near=PANDA_READY + 0.3)
    assert rr.solve_direct(problem, theta0=pose).converged


def test_start_pose_pose_task():
    problem = rr.examples.panda_pose_problem(N=10)
    near = PANDA_READY + 0.3
    pose = start_pose(problem, near=near)
    assert np.linalg.norm(problem.task_error(pose, 0.0)) < 1e-10
    problem.start_pose(pose)
    assert np.linalg.norm(pose - near) <= np.linalg.norm(problem.theta0 - near)
    assert within(pose, problem.joint_limits)


def test_start_pose_unreachable_within_limits():
    problem = rr.examples.paper_problem(theta0=None, joint_limits=(-0.1 * np.ones(3), 0.1 * np.ones(3)))
    with pytest.raises(rr.PoseError, match=r"start_pose: no pose on the task's start x\(t0\) = \[2, "):
        start_pose(problem)
