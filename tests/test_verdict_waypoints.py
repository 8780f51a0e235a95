"""A path from waypoints measured as the user gave it (issue 29, items 2 and 4).

The verdict checks tracking and orientation at every waypoint instant, sampled by the model's
sampler (not interpolated between nodes), reports the largest joint change between consecutive
waypoints (``joint_step``) and takes the user's tolerances; a Problem on such a path picks its N
from the path, and warns (:class:`~redres.GridWarning`) when a given N is too coarse for it.
The numbers in the comments were measured.
"""

import math
import warnings

import numpy as np
import pytest

import redres as rr
from redres.model.problem.checks import DEFAULT_N, GRID_TOLERANCE, MIN_PATH_N
from redres.model.tasks.path import waypoint_path
from redres.results.verdict import judge

ARM = rr.PlanarArm([1.0, 0.8, 0.6])
PLANAR = np.array([[2.0, 0.5], [1.5, 1.5], [0.5, 1.2], [0.8, 0.2]])


def _start_pose(arm, x0, theta):
    for _ in range(30):  # Gauss-Newton on f(θ) = x0
        theta = theta + np.linalg.pinv(arm.jacobian(theta)) @ (x0 - arm.forward_kinematics(theta))
    return theta


def _planar_fk(theta, lengths=(1.0, 0.8, 0.6)):
    """The end effector of the planar arm, by hand: Σ lᵢ (cos, sin)(θ₁ + … + θᵢ)."""
    phi = np.cumsum(theta, axis=-1)
    L = np.asarray(lengths)
    return np.stack([(L * np.cos(phi)).sum(-1), (L * np.sin(phi)).sum(-1)], axis=-1)


@pytest.fixture(scope="module")
def loop():
    """Two cycles of a four-waypoint loop on a planar arm, N = 80."""
    task = rr.PathTask.from_waypoints(PLANAR, period=2.0)
    theta0 = _start_pose(ARM, task.position(0.0), np.array([0.3, 0.5, 0.4]))
    return rr.solve_direct(rr.Problem(ARM, task, theta0=theta0, tf=4.0, N=80))


# -- the waypoint instants ---------------------------------------------------------------------
def test_waypoint_instants_cover_every_cycle_and_the_return():
    task = rr.PathTask.from_waypoints(PLANAR, period=2.0)
    index, t = task.waypoint_instants(0.0, 4.0)
    assert index.tolist() == [0, 1, 2, 3, 0, 1, 2, 3, 0]
    assert t[0] == 0.0 and t[4] == pytest.approx(2.0) and t[-1] == 4.0 and np.all(np.diff(t) > 0)
    assert np.abs(task.position(t) - PLANAR[index]).max() < 1e-12  # the spline is at its waypoints
    index, t = task.waypoint_instants(0.3, 1.9)  # inside one cycle
    assert index.tolist() == [1, 2, 3] and np.all((t > 0.3) & (t < 1.9))
    open_ = rr.PathTask.from_waypoints(PLANAR, period=3.0, closed=False)
    assert open_.waypoint_instants(0.0, 3.0)[0].tolist() == [0, 1, 2, 3]
    assert open_.waypoint_instants(0.0, 3.0)[1][-1] == 3.0
    pose = rr.PathTask.from_waypoints(np.c_[PLANAR, np.zeros(4)], 2.0, orientations=[np.eye(3)] * 4)
    assert waypoint_path(pose) is pose.translation and waypoint_path(task) is task
    assert waypoint_path(rr.Circle((1.5, 0.0), 0.2)) is None


# -- the waypoint checks -----------------------------------------------------------------------
def test_the_verdict_checks_every_waypoint_instant_by_the_sampler(loop):
    v, w = loop.verdict, loop.measurement.waypoints
    assert v.names[-4:] == ("waypoint_tracking", "joint_step", "periodicity", "rate_periodicity")
    assert w.waypoint.tolist() == [0, 1, 2, 3, 0, 1, 2, 3, 0] and w.joint.shape == (3, 9)
    # the state there is the sampler's, as a controller's samples are (sol.sample), not interpolated
    q = loop.problem.model.sample(loop.theta, loop.v, w.t).theta
    assert np.abs(q - w.joint.T).max() == 0.0
    lin = np.array([np.interp(w.t, loop.t, loop.theta[:, i]) for i in range(3)])
    assert np.abs(lin - w.joint).max() > 1e-3  # measured 3.5e-3 rad: the interpolation is another motion
    # the tracking error, by hand: the waypoint as given against the arm's end effector
    err = np.linalg.norm(PLANAR[w.waypoint] - _planar_fk(w.joint.T), axis=1)
    assert np.abs(err - w.position).max() < 1e-14
    check = v["waypoint_tracking"]
    k = int(np.argmax(err))
    assert check.value == pytest.approx(err.max(), abs=1e-15) and check.passed and check.kind == "tracking"
    assert check.detail == f"waypoint {w.waypoint[k]} at t = {w.t[k]:.4g} s"
    assert check.value < 1e-4  # measured 3.48e-5 at waypoint 0, t = 4 s (the nodes' tracking 3.48e-5)
    # the largest joint change between consecutive waypoints, not judged unless asked
    step = v["joint_step"]
    assert step.value == pytest.approx(np.abs(np.diff(w.joint, axis=1)).max(), abs=1e-15)
    assert step.tolerance == math.inf and step.passed and step.unit == "rad"
    assert step.value == pytest.approx(0.977, abs=0.005)  # measured 0.9766 rad (56°), joint1 from 2 to 3


def test_the_users_tolerances_judge_the_waypoints_and_the_report_names_the_worst(loop):
    w = loop.measurement.waypoints
    tight = loop.check(rr.Tolerances(tracking=1e-6, joint_step=math.radians(7)))
    assert {"tracking", "waypoint_tracking", "joint_step"} <= {c.name for c in tight.failed}
    text = str(tight)
    k = int(np.argmax(w.position))
    assert f"FAILED waypoint_tracking {w.position[k]:.3g} length units > 1e-06" in text
    assert f"waypoint {w.waypoint[k]} at t = {w.t[k]:.4g} s" in text
    steps = np.abs(np.diff(w.joint, axis=1))
    j, i = np.unravel_index(np.argmax(steps), steps.shape)
    big = steps.max()
    assert f"FAILED joint_step {big:.3g} rad ({math.degrees(big):.3g}°) > 0.122173 (7°)" in text
    assert f"joint{j + 1} from waypoint {w.waypoint[i]} to {w.waypoint[i + 1]}" in text
    # a passed check names its worst waypoint too
    assert f"passed waypoint_tracking {w.position[k]:.3g} length units <= 0.001 (worst: waypoint" in str(
        loop.verdict
    )
    # the defaults stay
    assert rr.Tolerances().tracking == 1e-3 and rr.Tolerances().joint_step == math.inf
    assert loop.feasible


def test_tolerances_flow_through_the_solve_and_solve_feasible():
    task = rr.PathTask.from_waypoints(PLANAR, period=2.0)
    theta0 = _start_pose(ARM, task.position(0.0), np.array([0.3, 0.5, 0.4]))
    pb = rr.Problem(ARM, task, theta0=theta0, tf=2.0, N=40)
    tol = {"joint_step": 0.5}
    sol = rr.solve_direct(pb, tolerances=tol)
    assert sol.tolerances.joint_step == 0.5 and sol.verdict["joint_step"].tolerance == 0.5
    assert [c.name for c in sol.verdict.failed] == ["joint_step"]  # measured 0.976 rad
    feas = rr.solve_feasible(pb, tolerances=tol, max_rounds=2)
    # no penalty weight acts on the step between waypoints: reported, not chased
    assert feas.extras["continuation_stop"] == "unfixable" and "joint_step" in feas.message


def test_a_pose_path_has_a_waypoint_orientation_check():
    pts = np.c_[0.3 * PLANAR, np.full(4, 0.3)]  # within the Panda's reach (0.5 × is not: 1.09 m out)
    Rs = [np.eye(3)] * 4
    task = rr.PathTask.from_waypoints(pts, 2.0, orientations=Rs)
    pb = rr.Problem(rr.examples.robot("panda"), task, tf=2.0)
    names = [c.name for c in judge(pb, np.zeros((pb.N + 1, 7)), np.zeros((pb.N + 1, 1))).checks]
    assert names[names.index("tracking") :][:5] == [
        "tracking",
        "orientation",
        "waypoint_tracking",
        "waypoint_orientation",
        "joint_step",
    ]


def test_tasks_not_from_waypoints_have_no_waypoint_checks():
    arm = rr.PlanarArm([1.0, 1.0, 1.0])
    pb = rr.Problem(arm, rr.Circle((1.5, 0.0), 0.2), theta0=[-1.3041, 1.3701, 1.0507], N=10)
    assert pb.N == 10
    sol = rr.solve_direct(pb)
    assert sol.measurement.waypoints is None and "joint_step" not in sol.verdict
    assert rr.Problem(arm, rr.Circle((1.5, 0.0), 0.2)).N == DEFAULT_N == 100


# -- a grid that fits the path -----------------------------------------------------------------
def _line(K=200, tf=9.0):
    a, b = np.array([0.4, -0.45, 0.3]), np.array([0.4, 0.45, 0.3])
    pts = a + np.linspace(0, 1, K)[:, None] * (b - a)
    R = np.diag([1.0, -1.0, -1.0])
    return rr.PathTask.from_waypoints(pts, period=tf, closed=False, orientations=[R] * K, name="line")


def _square(K=320, T=20.0):
    c = np.array([[0, 0], [0.5, 0], [0.5, 0.5], [0, 0.5], [0, 0]])
    u = np.arange(K) * 4 / K
    xy = c[u.astype(int)] + (u % 1)[:, None] * (c[u.astype(int) + 1] - c[u.astype(int)])
    return rr.PathTask.from_waypoints(np.c_[0.3 + xy, np.full(K, 0.3)], period=T, name="square")


def test_grid_size_is_the_least_n_check_grid_accepts():
    line = _line().translation
    assert line.grid_size(0, 9) == 399  # two intervals in each of its 199 segments of 45 ms
    square = _square()
    # a spline through the corners: the drift falls slower than h^4 at first (N >= 587 advised at
    # N = 100, 1220 at 540): grown until it passes, then bisected
    N = square.grid_size(0, 20)
    assert square.check_grid(0, 20, N) == [] and square.check_grid(0, 20, int(0.95 * N)) != []
    assert 1500 < N < 1900  # measured 1764
    assert square.grid_size(0, 20, 1e-4) < N  # measured 944


def test_a_problem_on_waypoints_picks_its_n_from_the_path():
    ur5 = rr.examples.robot("ur5")
    line = _line(K=50, tf=4.0).translation
    with warnings.catch_warnings():
        warnings.simplefilter("error", rr.GridWarning)
        pb = rr.Problem(ur5, line, tf=4.0, boundary="natural")
    # a straight line is tracked on any grid: the intervals of at most MAX_PATH_STEP decide
    assert pb.N == 40 and line.check_grid(0, 4.0, pb.N, segments=False) == []
    assert line.check_grid(0, 4.0, pb.N) != []  # the short segments' advice stays in the report
    few = rr.PathTask.from_waypoints([(0.4, -0.1, 0.3), (0.4, 0.1, 0.3)], period=2.0, closed=False)
    assert rr.Problem(ur5, few, tf=2.0, boundary="natural").N == MIN_PATH_N  # a straight segment
    # README: N = 28 integrates its eight-point loop to 0.1 mm; N=None takes 44 (1e-5 of its length)
    c8 = [(0.15, 0.05), (0.1, 0.1), (-0.1, 0.1), (-0.15, 0.05), (-0.15, -0.05), (-0.1, -0.1), (0.1, -0.1)]
    c8.append((0.15, -0.05))
    across, up = np.array([0, 1.0, 0]), np.array([-0.34, 0, 0.94])
    pts = [np.array([0.45, 0.0, 0.35]) + a * across + b * up for a, b in c8]
    readme = rr.PathTask.from_waypoints(pts, period=4.0)
    assert rr.Problem(ur5, readme, tf=4.0).N == 45  # >= 40: intervals of at most MAX_PATH_STEP
    with warnings.catch_warnings():
        warnings.simplefilter("error", rr.GridWarning)
        assert rr.Problem(ur5, readme, tf=4.0, N=28).N == 28


def test_a_given_n_too_coarse_for_the_path_warns_with_the_n_it_needs():
    ur5 = rr.examples.robot("ur5")
    square = _square()
    with pytest.warns(rr.GridWarning, match=r"N = 100 is too coarse for the path 'square'") as rec:
        pb = rr.Problem(ur5, square, tf=20.0, N=100)
    assert pb.N == 100  # kept: a test-size problem is still buildable
    text = str(rec[0].message)
    need = square.grid_size(0, 20, GRID_TOLERANCE, minimum=100)
    assert f"It needs N >= {need}" in text and "integration error" in text
    with warnings.catch_warnings():  # once per path and grid: replace() does not repeat it
        warnings.simplefilter("error", rr.GridWarning)
        pb.replace(pose_weight=0.5)
    line = _line().translation  # 199 segments shorter than 2 intervals, but straight: no warning
    assert any("segment(s)" in m for m in line.check_grid(0.0, 9.0, 100))
    with warnings.catch_warnings():
        warnings.simplefilter("error", rr.GridWarning)
        rr.Problem(ur5, line, tf=9.0, N=100, boundary="natural")


# -- checked independently: pinocchio on a Panda line of 200 waypoints ----------------------
@pytest.mark.slow  # a 7-dof solve, ~5 s
def test_the_waypoint_errors_match_pinocchio_on_a_panda_line_of_200_waypoints():
    pin = pytest.importorskip("pinocchio")
    arm = rr.examples.robot("panda")
    ready = np.array(rr.examples.PANDA_READY)
    K, tf = 200, 4.0
    s = np.linspace(0, 1, K)
    pts = np.array([0.45, -0.3, 0.35]) + s[:, None] * np.array([0.0, 0.6, 0.0])
    Rz = lambda g: np.array([[np.cos(g), -np.sin(g), 0], [np.sin(g), np.cos(g), 0], [0, 0, 1]])
    Rs = np.array([Rz(0.6 * x) @ np.asarray(arm.rotation(ready)) for x in s])  # turns 34° along it
    line = rr.PathTask.from_waypoints(pts, period=tf, closed=False, orientations=Rs, name="line")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", rr.GridWarning)
        prob = rr.Problem(arm, line, tf=tf, N=8, boundary="natural")  # coarse: errors to measure
    tol = rr.Tolerances(tracking=1e-4, orientation=math.radians(0.1), joint_step=math.radians(7))
    sol = rr.solve_direct(prob, theta0=rr.start_pose(prob, near=ready), tolerances=tol)
    w = sol.measurement.waypoints
    # a controller's samples at 199 Hz fall on the waypoints (every 4th)
    smp = sol.sample(rate=4 * (K - 1) / tf)
    assert np.abs(smp.t[::4] - w.t).max() < 1e-15 and np.abs(smp.q[::4] - w.joint.T).max() < 1e-15
    model = pin.buildModelFromUrdf(str(rr.examples.robot_urdf("panda")))
    data, frame = model.createData(), model.getFrameId(rr.examples.ROBOTS["panda"][1])
    pos, ang = [], []
    for k, q in enumerate(smp.q[::4]):
        pin.framesForwardKinematics(model, data, np.r_[q, np.zeros(model.nq - 7)])  # fingers closed
        M = data.oMf[frame]
        pos.append(np.linalg.norm(pts[k] - M.translation))
        ang.append(np.linalg.norm(pin.log3(Rs[k].T @ M.rotation)))
    # measured: 3.17e-5 m and 6.45e-5 rad (0.0037°) worst; redres and pinocchio agree to 4e-16
    assert np.abs(np.array(pos) - w.position).max() < 1e-14
    assert np.abs(np.array(ang) - w.orientation).max() < 1e-12
    v = sol.verdict
    assert v["waypoint_tracking"].value == pytest.approx(max(pos), abs=1e-14)
    assert v["waypoint_orientation"].value == pytest.approx(max(ang), abs=1e-12)
    assert 1e-5 < v["waypoint_tracking"].value < 1e-4 and v["waypoint_orientation"].passed
    steps = np.abs(np.diff(smp.q[::4], axis=0))
    assert v["joint_step"].value == pytest.approx(steps.max(), abs=1e-14)  # measured 0.57°
    assert v["joint_step"].passed and v.feasible
    # linear interpolation of the nodes would have reported another motion: 1.7 mm off the line
    lin = np.array([np.interp(w.t, prob.t, sol.theta[:, i]) for i in range(7)]).T
    off = []
    for k, q in enumerate(lin):
        pin.framesForwardKinematics(model, data, np.r_[q, np.zeros(model.nq - 7)])
        off.append(np.linalg.norm(pts[k] - data.oMf[frame].translation))
    assert max(off) > 1e-3


def test_a_window_past_an_open_paths_end_is_refused_and_one_short_of_it_warns():
    # a 0.6 m line of 200 waypoints lasting 6 s (period= is an open path's duration)
    arm = rr.PlanarArm([1.0, 1.0, 1.0])
    K = 200
    points = np.column_stack([np.full(K, 1.5), np.linspace(-0.3, 0.3, K)])
    path = rr.PathTask.from_waypoints(points, period=6.0, closed=False)
    with pytest.raises(
        rr.InvalidProblemError, match=r"runs past the open path, which runs from t = 0 to 6 s"
    ) as info:
        rr.Problem(arm, path, tf=9.0, boundary="natural")
    assert "extrapolated 0.3 beyond its last waypoint" in str(info.value) and "give tf <= 6" in str(
        info.value
    )
    with pytest.warns(rr.PathSpanWarning, match="tracks 100 of its 200 waypoints; give tf = 6"):
        short = rr.Problem(arm, path, tf=3.0, boundary="natural")
    assert short.N == 30
    with warnings.catch_warnings():
        warnings.simplefilter("error", rr.PathSpanWarning)
        short.replace(N=40)  # once per path and window
        rr.Problem(arm, path, tf=6.0, boundary="natural")  # the whole path: nothing to say
