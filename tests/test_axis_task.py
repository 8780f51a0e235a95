"""Tool-axis tasks (m = 5) on the UR5 from its shipped URDF: IK, the start pose, the 1-d manifold,
the direct solve and stage 2, checked against pinocchio's forward kinematics."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import redres as rr

HOME = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])


def _ur5_path() -> Path:
    pytest.importorskip("pinocchio")
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    path = Path(
        dist.locate_file("cmeel.prefix/share/example-robot-data/robots/ur_description/urdf/ur5_robot.urdf")
    )
    if not path.is_file():
        pytest.skip(f"no UR5 URDF at {path}")
    return path


def _direction(t):
    """The tool axis leans 0.3 rad off straight down and turns once around per period."""
    w = 2 * np.pi * t
    return ca.vertcat(0.3 * ca.cos(w), 0.3 * ca.sin(w), -1.0)


def _d(t) -> np.ndarray:
    d = np.array([0.3 * np.cos(2 * np.pi * t), 0.3 * np.sin(2 * np.pi * t), -1.0])
    return d / np.linalg.norm(d)


#: A bent torch: 12 cm out of the flange, its axis 0.6 rad off the flange's z axis. (With the
#: flange's own z axis, the last joint's, the free rotation would be that joint alone, idle.)
TOOL = ((0.0, 0.0, 0.12), (0.0, 0.6, 0.0))


@pytest.fixture(scope="module")
def ur5():
    return rr.SerialChain.from_urdf(_ur5_path(), end_effector="tool0", tool=TOOL)


def _problem(ur5, N):
    circle = rr.Circle(center=(0.45, 0.1, 0.3), radius=0.08, period=1.0)
    task = rr.AxisTask(circle, axis=(0, 0, 1), direction=_direction)
    pb = rr.Problem(ur5, task, N=N)
    return pb.replace(theta0=rr.start_pose(pb, near=HOME))


@pytest.fixture(scope="module")
def solved(ur5):
    return rr.solve_direct(_problem(ur5, 30))


def _pinocchio_frames(theta):
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(_ur5_path()))
    data, frame = model.createData(), model.getFrameId("tool0")
    tool = np.eye(4)
    tool[:3, :3], tool[:3, 3] = pin.rpy.rpyToMatrix(*TOOL[1]), TOOL[0]
    out = []
    for th in theta:
        pin.framesForwardKinematics(model, data, th)
        out.append(data.oMf[frame].homogeneous @ tool)
    return np.array(out)


@pytest.mark.slow  # the manifold's tracing, ~4 s
def test_an_axis_task_has_five_rows_and_one_degree_of_redundancy_on_a_six_dof_arm(ur5):
    pb = _problem(ur5, 6)
    assert pb.task.dim == 5 and pb.n - pb.m == 1 and pb.task.has_axis and not pb.task.has_orientation
    J = np.array(pb.model.jacobian(pb.theta0))
    assert J.shape == (5, 6) and np.linalg.matrix_rank(J, tol=1e-9) == 5
    # the null direction turns the tool about its own axis: the tool point and the axis stay put
    null = np.linalg.svd(J)[2][-1]
    Jw = np.array(ur5.geometric_jacobian(ca.DM(pb.theta0), orientation=True))[3:]
    a = ur5.rotation(pb.theta0)[:, 2]
    w = Jw @ null
    assert np.linalg.norm(np.cross(w, a)) < 1e-12 * np.linalg.norm(w) + 1e-12 and np.linalg.norm(w) > 0.1
    m = rr.SelfMotionManifold(pb)
    assert m.dim == 1 and m.traced


def test_ik_puts_the_tool_axis_along_a_direction(ur5):
    d = _d(0.3)
    result = rr.inverse_kinematics(ur5, (0.4, 0.2, 0.35), direction=d, axis=(0, 0, 1), guess=HOME)
    T = _pinocchio_frames([result.theta])[0]
    assert np.linalg.norm(T[:3, 3] - (0.4, 0.2, 0.35)) < 1e-10
    assert np.linalg.norm(np.cross(T[:3, 2], d)) < 1e-10 and T[:3, 2] @ d > 0  # sin of the angle
    with pytest.raises(rr.InvalidProblemError, match="not both"):
        rr.inverse_kinematics(ur5, (0.4, 0.2, 0.35), np.eye(3), direction=d)


@pytest.mark.slow  # one direct solve of the UR5, ~3 s
def test_a_direct_solve_tracks_the_position_and_the_axis_and_turns_about_it(solved):
    pb = solved.problem
    assert solved.success and solved.verdict.feasible
    assert solved.verdict["tracking"].value <= 1e-6 and solved.verdict["axis"].value <= 1e-6
    assert solved.verdict["axis"].unit == "rad"
    # independently, at the nodes, by pinocchio
    T = _pinocchio_frames(solved.theta)
    t = np.linspace(pb.t0, pb.tf, pb.N + 1)
    position = np.linalg.norm(T[:, :3, 3] - pb.task.position(t), axis=1)
    axis = np.linalg.norm(np.cross(T[:, :3, 2], np.array([_d(s) for s in t])), axis=1)  # sin φ
    assert position.max() <= 1e-6 and axis.max() <= 1e-6
    # the rotation about the axis: the tool's x axis in a frame normal to d(t)
    roll = []
    for Tk, s in zip(T, t, strict=True):
        e1 = np.array([1.0, 0, 0]) - _d(s)[0] * _d(s)
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(_d(s), e1)
        roll.append(np.arctan2(Tk[:3, 0] @ e2, Tk[:3, 0] @ e1))
    roll = np.unwrap(roll)
    assert np.ptp(roll) > 0.05, np.ptp(roll)  # free: it varies along the path (measured 0.2–0.4 rad)


@pytest.mark.slow  # 24 solves and the search, ~25 s
def test_stage_two_finds_the_best_of_a_brute_force_scan_of_the_manifold(ur5):
    pb = _problem(ur5, 10)
    manifold = rr.SelfMotionManifold(pb)
    scan = []
    for alpha, branch in manifold.grid(3):  # 8 branches: 24 poses
        sol = rr.solve_direct(pb, theta0=manifold.theta(alpha, branch))
        if sol.success and sol.verdict.feasible:
            scan.append(sol.cost)
    assert len(scan) >= 12
    result = rr.search_initial_pose(pb, manifold=manifold)
    assert result.best.verdict.feasible
    assert result.best.cost <= min(scan) * (1 + 1e-6)
