"""Joints by the robot's own names (Robot.joint_names) in the verdict, the constraint names, IK
messages and trajectories; the ROS JointTrajectory layout of Solution.to_json; the examples'
fingerprints (saved files and kernel caches are keyed by them) unchanged by the names."""

import itertools
import json

import numpy as np
import pytest

import redres as rr
from redres.results import trajectory as tr
from redres.results.verdict import judge

NAMES = ("arm_left_1_joint", "arm_left_2_joint", "arm_left_3_joint", "arm_left_4_joint")


def _joint(name, parent, child, xyz, axis):
    return (
        f"<joint name='{name}' type='revolute'><parent link='{parent}'/><child link='{child}'/>"
        f"<origin xyz='{xyz}'/><axis xyz='{axis}'/><limit lower='-3' upper='3' velocity='5'/></joint>"
    )


#: A spatial 4R arm (yaw, then three pitch joints): n = 4 for a 3-D position task.
URDF = (
    "<robot name='left_arm'>"
    + "".join(f"<link name='{k}'/>" for k in ("base", "l1", "l2", "l3", "l4", "tool"))
    + _joint(NAMES[0], "base", "l1", "0 0 0.3", "0 0 1")
    + _joint(NAMES[1], "l1", "l2", "0 0 0", "0 1 0")
    + _joint(NAMES[2], "l2", "l3", "0.4 0 0", "0 1 0")
    + _joint(NAMES[3], "l3", "l4", "0.3 0 0", "0 1 0")
    + "<joint name='tool_joint' type='fixed'><parent link='l4'/><child link='tool'/>"
    + "<origin xyz='0.2 0 0'/></joint>"
    + "</robot>"
)


@pytest.fixture(scope="module")
def arm_solution():
    robot = rr.SerialChain.from_urdf(URDF, end_effector="tool")
    task = rr.Circle(center=(0.55, 0.0, 0.35), radius=0.08, period=1.0, normal=(1.0, 0.0, 0.0))
    theta0 = rr.inverse_kinematics(robot, task.position(0.0), guess=[0.0, -0.5, 1.0, 0.5]).theta
    problem = rr.Problem(robot, task, theta0=theta0, tf=1.0, N=20)
    return rr.solve_direct(problem)


def test_a_urdf_robot_names_its_joints_in_the_verdict_and_the_constraints(arm_solution):
    sol = arm_solution
    robot = sol.problem.robot
    assert robot.joint_names == NAMES and robot.has_joint_names
    # limits that the motion crosses: joint 2 from its start on, joint 4's rate
    hi = np.full(4, np.inf)
    hi[1] = sol.theta[0, 1] - 0.01
    rates = np.full(4, np.inf)
    rates[3] = 0.5 * np.abs(sol.theta_dot[:, 3]).max()
    with pytest.warns(rr.JointLimitWarning, match=f"outside the joint limits: {NAMES[1]} at"):
        limited = rr.Problem(
            robot,
            sol.problem.task,
            theta0=sol.theta[0],
            tf=1.0,
            N=20,
            joint_limits=(np.full(4, -np.inf), hi),
            velocity_limits=(-rates, rates),
        )
    assert limited.state_constraint_names[:5] == (*(f"{k} upper" for k in NAMES), f"{NAMES[0]} lower")
    v = judge(limited, sol.theta, sol.v)
    assert v["joint_limits"].detail == f"{NAMES[1]} upper"
    assert v["velocity_limits"].detail in (f"{NAMES[3]} rate upper", f"{NAMES[3]} rate lower")
    assert f"{NAMES[1]} upper" in str(v)
    # and the default names of a robot without its own
    arm = rr.PlanarArm([1.0, 0.8, 0.6])
    assert arm.joint_names == ("joint1", "joint2", "joint3") and not arm.has_joint_names


def test_ik_messages_name_urdf_joints():
    robot = rr.SerialChain.from_urdf(
        URDF, end_effector="tool", joint_limits=([-3, -0.1, -3, -3], [3, 0.1, 3, 3])
    )
    with pytest.raises(rr.PoseError, match=f"has {NAMES[1]} at"):
        rr.inverse_kinematics(robot, (0.1, 0.0, 1.1), guess=[0.0, -1.2, 0.0, 0.0], starts=4)


def test_the_ros_layout_reads_back_as_the_samples(tmp_path, arm_solution):
    sol = arm_solution
    path = sol.to_json(tmp_path / "arm.json", rate=250.0, layout="ros")
    doc = json.loads(path.read_text())
    assert set(doc) == {"joint_names", "points"} and doc["joint_names"] == list(NAMES)
    traj = sol.sample(250.0)
    assert len(doc["points"]) == traj.t.size == 251
    assert set(doc["points"][0]) == {"positions", "velocities", "accelerations", "time_from_start"}
    for key, want in (("positions", traj.q), ("velocities", traj.qd), ("accelerations", traj.qdd)):
        np.testing.assert_array_equal(np.array([p[key] for p in doc["points"]]), want)  # exact
    stamps = [p["time_from_start"] for p in doc["points"]]
    assert all(set(s) == {"sec", "nanosec"} and 0 <= s["nanosec"] < 10**9 for s in stamps)
    ns = np.array([s["sec"] * 10**9 + s["nanosec"] for s in stamps])
    assert np.all(np.diff(ns) == 4_000_000)  # 250 Hz: exactly 4 ms apart
    assert stamps[-1] == {"sec": 1, "nanosec": 0}
    np.testing.assert_allclose(ns * 1e-9, traj.t - sol.problem.t0, rtol=0, atol=1e-15)
    assert list(tmp_path.iterdir()) == [path]
    with pytest.raises(rr.InvalidOptionError, match="unknown layout 'urdf'; choose one of: redres, ros"):
        sol.to_json(tmp_path / "x.json", layout="urdf")
    assert json.loads(sol.to_json(tmp_path / "own.json", rate=250.0).read_text())["joint_names"] == list(
        NAMES
    )


@pytest.mark.parametrize("rate", [3.0, 7.0, 500.0, 1e3 / 3, 999.999, 1e9, 3e9])
def test_ros_time_from_start_is_exact_and_never_goes_back(rate):
    from fractions import Fraction

    count = 4000
    stamps = tr.ros_time_from_start(count, rate)
    ns = [s["sec"] * 10**9 + s["nanosec"] for s in stamps]
    assert all(b >= a for a, b in itertools.pairwise(ns))
    if rate <= 1e9:
        assert all(b > a for a, b in itertools.pairwise(ns))
    exact = [Fraction(j) * 10**9 / Fraction(rate) for j in range(count)]
    assert max(abs(Fraction(n) - e) for n, e in zip(ns, exact, strict=True)) <= Fraction(1, 2)
    assert all(0 <= s["nanosec"] < 10**9 and isinstance(s["sec"], int) for s in stamps)


def test_ros_layout_of_several_cycles_keeps_counting(tmp_path, direct_con):
    doc = json.loads(direct_con.to_json(tmp_path / "two.json", rate=3.0, cycles=2, layout="ros").read_text())
    assert doc["joint_names"] == ["joint1", "joint2", "joint3"]  # a PlanarArm's defaults
    assert [p["time_from_start"] for p in doc["points"]][-3:] == [
        {"sec": 1, "nanosec": 333333333},
        {"sec": 1, "nanosec": 666666667},
        {"sec": 2, "nanosec": 0},
    ]


def test_the_examples_fingerprints_are_unchanged():
    ex = rr.examples
    assert [
        ex.paper_problem(True).fingerprint(),
        ex.paper_problem(False).fingerprint(),
        ex.panda_problem().fingerprint(),
        ex.panda_pose_problem().fingerprint(),
        ex.planar_problem(5, True).fingerprint(),
    ] == ["8ea0967e57944f73", "32b864ab367d8a4e", "7ca4d26fa0a38d1f", "41908ba15b005ed8", "de8e79311e48bf5e"]
