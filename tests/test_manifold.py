import casadi as ca
import numpy as np
import pytest

import redres as rr
from redres.drivers.stage2.manifold import wrap


@pytest.fixture(scope="module")
def analytic(paper_con):
    return rr.SelfMotionManifold(paper_con)


@pytest.fixture(scope="module")
def numeric(paper_con):
    return rr.SelfMotionManifold(paper_con, kind="numeric")


def test_every_pose_reaches_the_task_start(analytic, numeric, paper_con):
    x0 = paper_con.task.position(0.0)
    for M in (analytic, numeric):
        for alpha, branch in M.grid(72):
            try:
                th = M.theta(alpha, branch)
            except rr.PoseError:
                continue
            assert np.linalg.norm(paper_con.robot.forward_kinematics(th) - x0) < 1e-10


def test_the_papers_pose_is_on_the_upper_branch_at_alpha_1783(analytic, paper_con):
    alpha, branch = analytic.coordinates(paper_con.theta0)
    assert branch == 1 and alpha[0] == pytest.approx(1.783, abs=1e-3)
    np.testing.assert_allclose(analytic.theta(alpha, branch), paper_con.theta0, atol=1e-12)


def test_analytic_and_numeric_manifolds_cover_the_same_poses(analytic, numeric):
    # every analytic pose is on a traced component ...
    for alpha, branch in analytic.grid(36):
        try:
            th = analytic.theta(alpha, branch)
        except rr.PoseError:
            continue
        a, b = numeric.coordinates(th)
        assert np.linalg.norm(wrap(numeric.theta(a, b) - th, True)) < 1e-5
    # ... and every traced pose has analytic coordinates that reproduce it
    for th in numeric.components[0].poses[::7]:
        assert np.linalg.norm(wrap(analytic.theta(*analytic.coordinates(th)) - th, True)) < 1e-9
    # in the torus the two elbow branches join through the stretched-out wrist into one curve
    assert len(numeric.components) == 1


def test_unreachable_alpha_is_a_pose_error(analytic):
    with pytest.raises(rr.PoseError, match="out of reach"):
        analytic.theta([0.0], 1)


def test_feasibility_report(analytic, paper_con):
    assert analytic.feasible(paper_con.theta0)
    feas = [analytic.feasible(analytic.theta(a, b)) for a, b in analytic.grid(72) if abs(a[0]) > 0.3]
    assert 0 < sum(feas) < len(feas)


def test_numeric_chart_for_two_degrees_of_redundancy():
    arm = rr.PlanarArm([1.0, 0.9, 0.8, 0.7])
    th = np.array([0.2, 0.5, -0.4, 0.6])
    task = rr.Circle(arm.forward_kinematics(th) - [0.3, 0.0], 0.3)
    p = rr.Problem(arm, task, theta0=th, N=10)
    M = rr.SelfMotionManifold(p)
    assert M.kind == "numeric" and M.dim == 2
    for a in ([0.0, 0.0], [0.3, -0.2], [-0.5, 0.4]):
        q = M.theta(a)
        assert np.linalg.norm(arm.forward_kinematics(q) - task.position(0.0)) < 1e-10
    with pytest.raises(rr.InvalidOptionError, match="analytic"):
        rr.SelfMotionManifold(p, kind="analytic")


# -- prismatic joints are lengths, not angles ---------------------------------------------------------

#: A 4-joint arm on a 6 m rail: the prismatic carriage (0–6 m along x), then yaw, shoulder and elbow.
RAIL_URDF = """<robot name="rail">
  <link name="base"/><link name="carriage"/><link name="l1"/><link name="l2"/><link name="l3"/>
  <link name="tool"/>
  <joint name="rail" type="prismatic"><parent link="base"/><child link="carriage"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="6" effort="1" velocity="2"/></joint>
  <joint name="yaw" type="revolute"><parent link="carriage"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="3"/></joint>
  <joint name="shoulder" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="3"/></joint>
  <joint name="elbow" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="1 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="3"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="l3"/><child link="tool"/><origin xyz="1 0 0"/></joint>
</robot>"""


@pytest.fixture(scope="module")
def rail():
    """The rail arm tracking a circle of radius 0.3 m at x = 3 m (n − m = 1), N = 10."""
    robot = rr.SerialChain.from_urdf(RAIL_URDF, end_effector="tool")
    task = rr.Circle(center=(3.0, 1.0, 0.5), radius=0.3, normal=(0, 0, 1))
    start = rr.inverse_kinematics(robot, task.position(0.0), guess=[2.5, 1.0, -0.5, 1.0]).theta
    return rr.Problem(robot, task, theta0=start, N=10)


def test_a_rail_arms_manifold_keeps_its_carriage_on_the_rail(rail):
    # before: the carriage position was wrapped modulo 2π (2.2 m became -4.08 m, off the task start) and
    # the tracing raised "null-space continuation did not close the self-motion curve"
    assert rail.robot.revolute.tolist() == [False, True, True, True]
    man = rr.SelfMotionManifold(rail, step=0.05, samples=16)
    x0 = rail.task.position(0.0)
    poses = [*(p for c in man.components for p in c.poses), *man.spread(8, samples=100)]
    assert max(np.linalg.norm(rail.robot.forward_kinematics(th) - x0) for th in poses) < 1e-9
    rail_positions = np.array(poses)[:, 0]
    assert 1.5 < rail_positions.min() and rail_positions.max() < 5.1  # measured 1.58 ... 5.02 m
    for alpha, branch in man.grid(6):
        assert np.linalg.norm(rail.robot.forward_kinematics(man.theta(alpha, branch)) - x0) < 1e-9
    res = rr.search_initial_pose(
        rail, manifold=man, grid_points=4, progress=False, refine=False, compiled=False
    )
    assert res.best.converged and np.isfinite(res.best.cost)  # before: SearchError, no initial pose solved
    assert np.linalg.norm(rail.robot.forward_kinematics(res.theta0) - x0) < 1e-9


def test_a_generic_robot_knows_its_prismatic_joints():
    th = ca.SX.sym("q", 3)
    slide = ca.vertcat(th[0] + ca.cos(th[1]) + ca.cos(th[1] + th[2]), ca.sin(th[1]) + ca.sin(th[1] + th[2]))
    robot = rr.Robot(ca.Function("pts", [th], [slide], ["theta"], ["ee"]), "ee")
    assert robot.revolute.tolist() == [False, True, True]  # a turn by 2π moves the slide's points
    assert rr.PlanarArm([1.0, 1.0]).revolute.all() and rr.examples.panda().revolute.all()
    with pytest.raises(rr.InvalidProblemError, match=r"joint\(s\) 1 are declared revolute"):
        rr.Robot(ca.Function("pts", [th], [slide], ["theta"], ["ee"]), "ee", revolute=True)
    still = rr.Robot(
        ca.Function("pts", [th], [slide], ["theta"], ["ee"]), "ee", revolute=[False, False, True]
    )
    assert still.revolute.tolist() == [False, False, True]
    assert still.fingerprint() != robot.fingerprint()
