"""Trajectories out (issue 14, item 4): samples at a controller's rate, CSV and JSON, limits at that rate.

The numbers are those of the constrained paper example solved with solve_direct (N = 100, h = 0.01 s,
one RK4 substep) and, in the slow tier, of panda_problem(N=10) on the Panda read from its URDF.
"""

import copy
import json
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import redres as rr
from redres.results import trajectory as tr

PANDA_URDF = Path(__file__).parent / "data" / "panda_dh.urdf"


def _node_samples(sol, traj):
    """Indices of the samples at the node times t_k (all of them must be on the rate's grid)."""
    j = np.rint((sol.t - traj.t[0]) * traj.rate).astype(int)
    np.testing.assert_allclose(traj.t[j], sol.t, rtol=0, atol=1e-12)
    return j


def _fd_errors(sol, per_interval, substeps=None, intervals=None):
    """max |central difference − analytic| of positions→velocities and velocities→accelerations.

    Sampled by the Function that Solution.sample uses, ``per_interval`` steps inside each of the
    given intervals (the acceleration jumps at the nodes, so no difference straddles one).
    """
    pb = sol.problem
    ks = np.arange(pb.N) if intervals is None else np.asarray(intervals)
    tau = np.linspace(0.0, pb.h, per_interval + 1)
    k, tau = np.repeat(ks, tau.size), np.tile(tau, ks.size)
    f = pb.model.sampler(substeps, accelerations=True).map(k.size)
    q, qd, qdd = (
        np.array(o).T.reshape(ks.size, -1, pb.n)
        for o in f(sol.theta[k].T, sol.v[k].T, sol.v[k + 1].T, pb.t[k][None, :], tau[None, :])
    )
    dt = pb.h / per_interval
    fd_v = (q[:, 2:] - q[:, :-2]) / (2 * dt)
    fd_a = (qd[:, 2:] - qd[:, :-2]) / (2 * dt)
    return np.abs(fd_v - qd[:, 1:-1]).max(), np.abs(fd_a - qdd[:, 1:-1]).max()


def _node_violations(sol):
    """The violations at the node states only (what a check at the nodes would see)."""
    pb = sol.problem
    r = np.array(pb.model.state_constraints.map(pb.N + 1)(sol.theta.T))
    out = {}
    if pb.joint_limits is not None:
        out["joint_limits"] = max(0.0, r[: 2 * pb.n].max())
    th = ca.SX.sym("theta", pb.n)
    for ob in pb.obstacles:
        depth = ca.Function("depth", [th], [ob.penetration(pb.robot, th)]).map(pb.N + 1)
        out[ob.name] = max(0.0, np.array(depth(sol.theta.T)).max())
    if pb.velocity_limits is not None:
        lo, hi = pb.velocity_limits
        out["velocity_limits"] = max(0.0, (sol.theta_dot - hi).max(), (lo - sol.theta_dot).max())
    return out


def test_samples_at_node_times_are_the_nodes(direct_con, paper_con):
    traj = direct_con.sample(rate=500.0)
    assert traj.t.shape == (501,) and traj.q.shape == traj.qd.shape == traj.qdd.shape == (501, 3)
    assert traj.t[0] == 0.0 and traj.t[-1] == 1.0  # t_f falls on the 500 Hz grid: included
    j = _node_samples(direct_con, traj)
    # same RK4 as Model.step (one substep): measured 0.0 difference
    np.testing.assert_allclose(traj.q[j], direct_con.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.qd[j], direct_con.theta_dot, rtol=0, atol=1e-12)
    # the end of each interval, integrated from its start node, is the next node
    f = paper_con.model.sampler(accelerations=True)
    v, th, t = direct_con.v, direct_con.theta, paper_con.t
    ends = np.array([np.array(f(th[k], v[k], v[k + 1], t[k], paper_con.h)[0]).ravel() for k in range(100)])
    np.testing.assert_allclose(ends, th[1:], rtol=0, atol=1e-12)
    assert traj.joint_names == ("joint1", "joint2", "joint3")  # a PlanarArm's: Robot.joint_names
    assert set(np.unique(traj.interval)) == set(range(100))


def test_a_finer_integration_differs_by_the_integration_error(direct_con):
    coarse, fine = direct_con.sample(500.0), direct_con.sample(500.0, substeps=8)
    err = np.abs(fine.q - coarse.q).max()
    assert 1e-11 < err < 1e-8  # measured 1.6e-9 rad: the model's RK4 error at h = 0.01 s
    assert np.abs(fine.qd - coarse.qd).max() < 1e-8  # measured 1.4e-9 rad/s


def test_velocities_and_accelerations_agree_with_finite_differences(direct_con):
    every5 = range(0, 100, 5)
    (v10, a10), (v20, a20) = (_fd_errors(direct_con, m, 8, every5) for m in (100, 200))
    # measured (dt = 1e-4, 5e-5 s): 2.7e-7 / 6.7e-8 rad/s, 4.9e-6 / 1.2e-6 rad/s² (|q̇| <= 2.1, |q̈| <= 31)
    assert v20 < 2e-7 and a20 < 4e-6
    assert v10 / v20 > 3 and a10 / a20 > 3  # O(dt²): the differences' own error, nothing else
    # with the model's one substep, d/dτ of one RK4 step differs from g by its error: 8e-7 rad/s
    v1, _ = _fd_errors(direct_con, 200)
    assert v1 < 2e-6


def test_velocity_is_continuous_at_nodes_and_acceleration_jumps(direct_con, paper_con):
    f = paper_con.model.sampler(accelerations=True)
    v, th, t, h = direct_con.v, direct_con.theta, paper_con.t, paper_con.h
    left = [np.array(o).ravel() for o in f(th[49], v[49], v[50], t[49], h)]
    right = [np.array(o).ravel() for o in f(th[50], v[50], v[51], t[50], 0.0)]
    np.testing.assert_allclose(left[0], right[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(left[1], right[1], rtol=0, atol=1e-12)  # measured 3e-15
    jumps = [
        np.abs(
            np.array(f(th[k - 1], v[k - 1], v[k], t[k - 1], h)[2])
            - np.array(f(th[k], v[k], v[k + 1], t[k], 0.0)[2])
        ).max()
        for k in range(1, 100)
    ]
    assert max(jumps) > 1.0  # measured 9.8 rad/s² (median 0.1): the slope of v changes at a node


def test_several_cycles_repeat_the_motion_shifted_by_the_period(direct_con):
    one, three = direct_con.sample(500.0), direct_con.sample(500.0, cycles=3)
    assert three.t.shape == (1501,) and three.t[-1] == 3.0 and three.cycles == 3
    for i in (1, 2):
        sl = slice(500 * i, 500 * i + 500)
        np.testing.assert_allclose(three.t[sl], one.t[:-1] + i, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(three.q[sl], one.q[:-1])
        np.testing.assert_array_equal(three.qdd[sl], one.qdd[:-1])
    np.testing.assert_array_equal(three.q[-1], direct_con.theta[-1])  # the last sample is θ(t_f)
    np.testing.assert_array_equal(three.q[500], direct_con.theta[0])  # a boundary starts a cycle
    # the motion jumps at a boundary by exactly the periodicity error (8.5e-4 rad here)
    jump = np.abs(one.q[-1] - three.q[500]).max()
    assert jump == pytest.approx(direct_con.periodicity_error, rel=1e-12)
    assert 1e-4 < jump < 2e-3


def test_cycles_need_a_periodic_problem(direct_con, paper_con):
    sol = copy.copy(direct_con)
    sol.problem = paper_con.replace(boundary="natural")
    with pytest.raises(rr.InvalidOptionError, match="periodic"):
        sol.sample(cycles=2)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"rate": 0.0}, "rate"),
        ({"rate": -500.0}, "rate"),
        ({"rate": float("nan")}, "rate"),
        ({"rate": "fast"}, "rate"),
        ({"cycles": 0}, "cycles"),
        ({"cycles": 1.5}, "cycles"),
        ({"cycles": True}, "cycles"),
        ({"substeps": 0}, "substeps"),
    ],
)
def test_bad_options_are_clear_errors(direct_con, kwargs, match):
    with pytest.raises(rr.InvalidOptionError, match=match):
        direct_con.sample(**kwargs)


def test_sampling_needs_the_problem(direct_con):
    sol = copy.copy(direct_con)
    sol.problem = None
    with pytest.raises(rr.FileFormatError, match="no problem attached"):
        sol.sample()


def test_a_rate_off_the_period_stops_before_tf(direct_con):
    traj = direct_con.sample(rate=7.5)  # 1 s at 7.5 Hz: 0, 2/15, ..., 14/15
    np.testing.assert_allclose(traj.t, np.arange(8) / 7.5, rtol=0, atol=1e-15)
    fine = direct_con.sample(rate=7500.0)  # the same instants, and more
    np.testing.assert_allclose(traj.q, fine.q[::1000], rtol=0, atol=1e-12)
    two, fine2 = direct_con.sample(rate=7.5, cycles=2), direct_con.sample(rate=7500.0, cycles=2)
    assert two.t.size == 16 and two.t[-1] == pytest.approx(2.0, abs=1e-15)
    np.testing.assert_allclose(two.q, fine2.q[::1000], rtol=0, atol=1e-12)
    np.testing.assert_allclose(two.qdd, fine2.qdd[::1000], rtol=0, atol=1e-9)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        # before: std::bad_alloc aborted the process
        (lambda s, p: s.to_csv(p / "t.csv", rate=1e7), r"10,000,001 samples of 3 joints; writing them as CSV "
         r"needs about 6\.71 GiB, more than MAX_TRAJECTORY_BYTES = 1 GiB: use rate <= 1\.491e\+06 Hz"),
        # before: ran for minutes
        (lambda s, p: s.sample(rate=1e7), r"sampling them needs about 4\.47 GiB"),
        # before: asked numpy for 7.28 TiB
        (lambda s, p: s.sample(cycles=10**9), r"500,000,000,001 samples .* use cycles <= 4,473 at 500 Hz"),
        (lambda s, p: s.to_json(p / "t.json", rate=1e6), r"writing them as JSON needs about 2\.09 GiB"),
        # before: 700 kHz ran 169 s to 5.35 GB and a MemoryError (checked as plain samples)
        (lambda s, p: s.to_json(p / "t.json", rate=1e6, layout="ros"),
         r"writing them as a ROS JointTrajectory in JSON needs about 1\.34 GiB.*use rate <= 7\.457e\+05 Hz"),
        (lambda s, p: s.violations_at(rate=1e8), r"100,000,001 samples"),
    ],
)  # fmt: skip
def test_rates_and_cycles_are_checked_against_a_size_limit_first(direct_con, tmp_path, call, message):
    t0 = time.perf_counter()
    with pytest.raises(rr.InvalidOptionError, match=message):
        call(direct_con, tmp_path)
    assert time.perf_counter() - t0 < 0.5 and not list(tmp_path.iterdir())  # before anything is computed


def test_the_size_limit_is_the_modules_constant(direct_con, monkeypatch):
    assert tr.MAX_TRAJECTORY_BYTES == 2**30
    monkeypatch.setattr(tr, "MAX_TRAJECTORY_BYTES", 101 * 10 * tr.BYTES_PER_VALUE["sample"])
    assert direct_con.sample(rate=100.0).t.size == 101  # exactly at the limit
    with pytest.raises(rr.InvalidOptionError, match="MAX_TRAJECTORY_BYTES"):
        direct_con.sample(rate=101.0)


def test_the_ros_layout_is_streamed_as_the_document_it_writes(tmp_path, direct_con):
    """The ROS file is the indented JSON of :func:`to_ros_dict`, written without a copy of it."""
    path = direct_con.to_json(tmp_path / "ros.json", rate=40.0, layout="ros")
    assert path.read_text() == json.dumps(tr.to_ros_dict(direct_con.sample(rate=40.0)), indent=2)
    assert tr.BYTES_PER_VALUE["ros"] < tr.BYTES_PER_VALUE["json"]  # 122-133 measured, 435 before
    (tmp_path / "link").symlink_to(tmp_path / "ros.json")
    with pytest.raises(rr.FileAccessError, match="it is a symbolic link"):  # before the samples
        direct_con.to_json(tmp_path / "link", rate=40.0, layout="ros")


def test_csv_round_trip(tmp_path, direct_con):
    path = direct_con.to_csv(tmp_path / "traj.csv", rate=250.0, cycles=2)
    traj = direct_con.sample(250.0, cycles=2)
    header = path.read_text().splitlines()[0].split(",")
    assert header == ["t", "q1", "q2", "q3", "qd1", "qd2", "qd3", "qdd1", "qdd2", "qdd3"]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (501, 10)
    np.testing.assert_array_equal(data, np.column_stack([traj.t, traj.q, traj.qd, traj.qdd]))  # 17 digits
    head, back = tr.read_csv(path)
    assert head == header
    np.testing.assert_array_equal(back, data)
    assert list(tmp_path.iterdir()) == [path]  # atomic: no temporary file left


def test_csv_with_joint_names(tmp_path, direct_con, monkeypatch):
    robot = type(direct_con.problem.robot)
    monkeypatch.setattr(robot, "_joint_names", ("shoulder", "elbow", "wrist"))
    path = direct_con.to_csv(tmp_path / "named.csv", rate=100.0)
    header = path.read_text().splitlines()[0].split(",")
    assert header[:4] == ["t", "q_shoulder", "q_elbow", "q_wrist"]
    assert header[4] == "qd_shoulder" and header[-1] == "qdd_wrist"


def test_joint_names_come_from_the_urdf():
    robot = rr.SerialChain.from_urdf(PANDA_URDF, end_effector="ee")
    assert tr.joint_names(robot) == tuple(f"joint{i}" for i in range(1, 8))
    assert robot.joint_names == tr.joint_names(robot) and robot.has_joint_names
    arm = rr.PlanarArm([1.0, 1.0])
    assert tr.joint_names(arm) is None and not arm.has_joint_names
    assert arm.joint_names == ("joint1", "joint2")  # the names of its joints' points
    assert tr.joint_units(robot, 7) == ("rad",) * 7


def test_json_round_trip(tmp_path, direct_con, paper_con):
    path = direct_con.to_json(tmp_path / "traj.json", rate=200.0)
    doc = json.loads(path.read_text())
    for key in (
        "joint_names",
        "units",
        "rate",
        "t",
        "position",
        "velocity",
        "acceleration",
        "problem_fingerprint",
    ):
        assert key in doc
    traj = direct_con.sample(200.0)
    assert doc["joint_names"] == ["joint1", "joint2", "joint3"] and doc["rate"] == 200.0
    assert doc["units"] == {
        "t": "s",
        "position": ["rad"] * 3,
        "velocity": ["rad/s"] * 3,
        "acceleration": ["rad/s^2"] * 3,
    }
    assert doc["problem_fingerprint"] == paper_con.fingerprint()
    np.testing.assert_array_equal(doc["t"], traj.t)
    np.testing.assert_array_equal(np.array(doc["position"]), traj.q)  # repr floats: exact
    np.testing.assert_array_equal(np.array(doc["velocity"]), traj.qd)
    np.testing.assert_array_equal(np.array(doc["acceleration"]), traj.qdd)
    assert doc["periodicity_error"] == direct_con.periodicity_error
    assert list(tmp_path.iterdir()) == [path]


def test_violations_at_1khz_cover_the_nodes(direct_con):
    at = direct_con.violations_at(1000.0)
    nodes = _node_violations(direct_con)
    assert set(at.violations) == set(nodes) == {"joint_limits", "r7", "velocity_limits"}
    for k, val in nodes.items():
        assert at.violations[k] >= val
    # measured: joint limits 5.9e-3 rad, r7 8.3e-3 (depth), rates 0.108 rad/s (nodes: rates 0.108 too)
    assert at.violations["velocity_limits"] > 0.1 and at.violations["joint_limits"] > 1e-3
    # at 1 kHz the instants are those of the verdict (10 per interval): the same to 4e-12
    for k, val in direct_con.violations().items():
        assert at.violations[k] == pytest.approx(val, abs=1e-9)
    assert at.samples == 1001 and at.max_violation == max(at.violations.values())
    traj = direct_con.sample(1000.0)
    np.testing.assert_array_equal(at.max_acceleration, np.abs(traj.qdd).max(axis=0))
    np.testing.assert_array_equal(at.max_velocity, np.abs(traj.qd).max(axis=0))
    assert 10 < at.max_acceleration.max() < 100  # measured 30.6 rad/s²
    assert at.tracking_error < 1e-6 and at.tracking_error >= direct_con.tracking_error - 1e-15
    finer = direct_con.violations_at(2000.0)  # its instants include those of 1 kHz
    for k, val in at.violations.items():
        assert finer.violations[k] >= val - 1e-12


@pytest.fixture(scope="module")
def panda_urdf_solution():
    robot = rr.SerialChain.from_urdf(PANDA_URDF, end_effector="ee")
    problem = rr.examples.panda_problem(N=10, robot=robot)
    return rr.solve_direct(problem)


@pytest.mark.slow
def test_panda_from_urdf_trajectory(tmp_path, panda_urdf_solution):
    sol = panda_urdf_solution
    traj = sol.sample(500.0)
    assert traj.q.shape == (1001, 7) and traj.t[-1] == 2.0
    j = _node_samples(sol, traj)
    np.testing.assert_allclose(traj.q[j], sol.theta, rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.qd[j], sol.theta_dot, rtol=0, atol=1e-12)
    assert traj.joint_names == tuple(f"joint{i}" for i in range(1, 8))
    # h = 0.2 s with one substep: a finer integration differs by the model's error, 5e-4 rad
    fine = sol.sample(500.0, substeps=8)
    assert 1e-5 < np.abs(fine.q - traj.q).max() < 5e-3
    v_err, a_err = _fd_errors(sol, 200, 8, [0, 5, 9])  # dt = 1e-3 s
    assert v_err < 5e-5 and a_err < 2e-4  # measured 9.5e-6 rad/s, 4.6e-5 rad/s² (8 substeps of 0.025 s)
    path = sol.to_csv(tmp_path / "panda.csv", rate=500.0)
    header = path.read_text().splitlines()[0].split(",")
    assert header[1] == "q_joint1" and header[8] == "qd_joint1" and header[-1] == "qdd_joint7"
    np.testing.assert_array_equal(np.loadtxt(path, delimiter=",", skiprows=1)[:, 1:8], traj.q)
    doc = json.loads(sol.to_json(tmp_path / "panda.json", rate=500.0).read_text())
    assert doc["joint_names"] == list(traj.joint_names)
    np.testing.assert_array_equal(np.array(doc["acceleration"]), traj.qdd)
    at = sol.violations_at(1000.0)
    for k, val in _node_violations(sol).items():
        assert at.violations[k] >= val
    assert at.max_acceleration.shape == (7,) and 1.0 < at.max_acceleration.max() < 100.0  # measured 9.6
    assert at.tracking_error >= sol.tracking_error * (1 - 1e-9)  # 4.9e-4 m at the nodes already (N = 10)
