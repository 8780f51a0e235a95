"""PathTask: splines through waypoints, their timing, orientations, CSV files and grid checks."""

import casadi as ca
import numpy as np
import pytest

import redres as rr
from redres.model.tasks import PathTask, splines

PLANAR = np.array([[2.0, 0.5], [1.5, 1.5], [0.5, 1.2], [0.8, 0.2]])
SPATIAL = np.array([[0.5, 0.0, 0.4], [0.3, 0.3, 0.5], [0.0, 0.4, 0.3], [0.2, -0.1, 0.2], [0.4, -0.2, 0.5]])
SQUARE = np.array([[1.8, 0.0], [1.2, 0.6], [0.6, 0.0], [1.2, -0.6]])


def _acceleration(task):
    """ẍ(t) as a CasADi Function, by autodiff of the task's own ẋ(t)."""
    t = ca.SX.sym("t")
    return ca.Function("a", [t], [ca.jacobian(task.velocity(t), t)])


def _trapezoid(y, x):
    return float(np.sum((y[1:] + y[:-1]) * np.diff(x)) / 2)  # np.trapezoid needs numpy >= 2


def _left(t):
    return np.nextafter(t, -np.inf)


def _cases():
    return {
        "closed-2d-arc": PathTask(PLANAR, period=2.0),
        "closed-3d-arc": PathTask(SPATIAL, period=3.0),
        "open-2d-arc": PathTask(PLANAR, period=2.0, closed=False),
        "closed-2d-times": PathTask(PLANAR, times=[0.5, 0.9, 1.6, 2.0, 2.7]),
        "open-3d-times": PathTask(SPATIAL, times=[0.0, 0.3, 1.0, 1.2, 2.0], closed=False),
    }


CASES = _cases()


@pytest.fixture(params=list(CASES), scope="module")
def path(request):
    return CASES[request.param]


def test_passes_through_the_waypoints_at_the_knot_times(path):
    K = len(path.waypoints)
    np.testing.assert_allclose(path.position(path.knot_times[:K]), path.waypoints, rtol=0, atol=1e-12)
    if path.closed:  # the return time is the first point again, and so on for later cycles
        np.testing.assert_allclose(path.position(path.knot_times[K]), path.waypoints[0], atol=1e-12)
        for cycles in (1, 2, 5, -1):
            t = path.knot_times[:K] + cycles * path.period
            np.testing.assert_allclose(path.position(t), path.waypoints, rtol=0, atol=1e-12)


def test_is_c2_across_every_knot(path):
    acc = _acceleration(path)
    K = len(path.waypoints)
    inner = range(1, K) if not path.closed else range(1, K + 1)
    for k in inner:
        tk = path.knot_times[k]
        right = path.knot_times[0] if k == K else tk  # the wrap-around knot of a closed path
        np.testing.assert_allclose(path.position(_left(tk)), path.position(right), atol=1e-12)
        np.testing.assert_allclose(path.velocity(_left(tk)), path.velocity(right), rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            np.array(acc(_left(tk))).ravel(), np.array(acc(right)).ravel(), rtol=0, atol=1e-9
        )
    # and the jumps are real elsewhere: the third derivative differs across a knot
    t = ca.SX.sym("t")
    jerk = ca.Function("j", [t], [ca.jacobian(acc(t), t)])
    tk = path.knot_times[1]
    assert np.abs(np.array(jerk(_left(tk))) - np.array(jerk(tk))).max() > 1e-3


def test_open_paths_have_natural_ends():
    for task in (CASES["open-2d-arc"], CASES["open-3d-times"]):
        acc = _acceleration(task)
        t0, tf = task.knot_times[0], task.knot_times[-1]
        np.testing.assert_allclose(np.array(acc(t0)).ravel(), 0, atol=1e-9)
        np.testing.assert_allclose(np.array(acc(_left(tf))).ravel(), 0, atol=1e-9)
        assert task.period is None
        assert task.duration == pytest.approx(tf - t0)


@pytest.mark.parametrize("tol", [1e-6, 1e-9])
@pytest.mark.parametrize("closed", [True, False])
def test_arc_length_timing_gives_a_constant_speed(tol, closed):
    task = PathTask(SPATIAL, period=3.0, closed=closed, speed_tolerance=tol)
    t = np.linspace(0, 3.0, 6001)
    speed = np.linalg.norm(task.velocity(t), axis=1)
    assert task.speed == pytest.approx(task.length / 3.0, rel=1e-14)
    assert np.abs(speed / task.speed - 1).max() <= tol
    # the length agrees with the integral of |ẋ| by the trapezoid rule on the fine grid
    assert _trapezoid(speed, t) == pytest.approx(task.length, rel=1e-6)


def test_arc_length_path_lies_on_the_chordal_spline():
    scipy_interpolate = pytest.importorskip("scipy.interpolate")
    task = CASES["closed-3d-arc"]
    Y = np.vstack([SPATIAL, SPATIAL[:1]])
    s = np.r_[0, np.cumsum(np.linalg.norm(np.diff(Y, axis=0), axis=1))]
    S = scipy_interpolate.CubicSpline(s, Y, bc_type="periodic")
    t = np.linspace(0, 3.0, 37)[1:-1]
    X = task.position(t)
    for x, sig in zip(X, t / 3.0 * s[-1], strict=True):  # project x on S by Newton from its share
        for _ in range(8):
            r, d1 = S(sig) - x, S(sig, 1)
            sig -= (r @ d1) / (d1 @ d1 + r @ S(sig, 2))
        assert np.linalg.norm(S(sig) - x) < 1e-10


def test_timed_path_is_the_interpolating_spline_with_its_own_derivative():
    scipy_interpolate = pytest.importorskip("scipy.interpolate")
    task = CASES["closed-2d-times"]
    times = np.array([0.5, 0.9, 1.6, 2.0, 2.7])
    S = scipy_interpolate.CubicSpline(times, np.vstack([PLANAR, PLANAR[:1]]), bc_type="periodic")
    t = np.r_[np.linspace(0.5, 2.7, 45), times]
    np.testing.assert_allclose(task.position(t), S(t), atol=1e-12)
    np.testing.assert_allclose(task.velocity(t), S(t, 1), atol=1e-11)
    np.testing.assert_allclose(np.array(_acceleration(task).map(t.size)(t)).T, S(t, 2), atol=1e-10)
    open_ = CASES["open-3d-times"]
    times = [0.0, 0.3, 1.0, 1.2, 2.0]
    S = scipy_interpolate.CubicSpline(times, SPATIAL, bc_type="natural")
    t = np.linspace(0, 2, 41)
    np.testing.assert_allclose(open_.position(t), S(t), atol=1e-12)
    np.testing.assert_allclose(open_.velocity(t), S(t, 1), atol=1e-11)


def test_velocity_matches_finite_differences(path):
    rng = np.random.default_rng(3)
    lo, hi = path.knot_times[0], path.knot_times[-1]
    t = np.r_[rng.uniform(lo, hi, 20), path.knot_times[1:-1] + 1e-3]
    if path.closed:
        t = np.r_[t, rng.uniform(lo - 2 * path.period, hi + 3 * path.period, 10)]
    eps = 1e-6
    fd = (path.position(t + eps) - path.position(t - eps)) / (2 * eps)
    np.testing.assert_allclose(path.velocity(t), fd, rtol=0, atol=1e-7 * np.abs(fd).max())


@pytest.mark.parametrize("name", [k for k, v in CASES.items() if v.closed])
def test_closed_paths_are_periodic(name):
    path = CASES[name]
    t = np.random.default_rng(4).uniform(-5, 5, 50)
    for cycles in (1, 3, -2):
        np.testing.assert_allclose(path.position(t + cycles * path.period), path.position(t), atol=1e-12)
        np.testing.assert_allclose(path.velocity(t + cycles * path.period), path.velocity(t), atol=1e-9)


def test_information_attributes():
    task = CASES["closed-2d-arc"]
    assert task.dim == 2 and task.closed and task.period == 2.0 == task.duration
    assert task.knot_times.shape == (5,) and task.knot_times[0] == 0.0 and task.knot_times[-1] == 2.0
    chords = np.linalg.norm(np.diff(np.vstack([PLANAR, PLANAR[:1]]), axis=0), axis=1)
    assert chords.sum() < task.length < 1.2 * chords.sum()
    # knot times are proportional to the arc length of each segment
    seg = np.diff(task.knot_times) * task.speed
    assert seg.sum() == pytest.approx(task.length, rel=1e-14)
    assert not task.waypoints.flags.writeable
    timed = CASES["closed-2d-times"]
    assert timed.speed is None and timed.knot_times[0] == 0.5 and timed.period == pytest.approx(2.2)
    assert timed.pieces == 4
    assert "PathTask" in repr(task) and "arc length" in repr(task)


def test_a_repeated_first_point_at_the_end_is_dropped():
    closed = np.vstack([PLANAR, PLANAR[:1]])
    a, b = PathTask(PLANAR, period=2.0), PathTask(closed, period=2.0)
    assert b.waypoints.shape == PLANAR.shape
    t = np.linspace(0, 2, 13)
    np.testing.assert_array_equal(a.position(t), b.position(t))
    # with times, the duplicate's time is the return time
    c = PathTask(closed, times=[0.5, 0.9, 1.6, 2.0, 2.7])
    np.testing.assert_allclose(c.position(t), CASES["closed-2d-times"].position(t), atol=1e-15)
    with pytest.raises(rr.InvalidProblemError, match="repeats the first"):
        PathTask(closed, times=[0, 1, 2, 3, 4, 5])


def test_closed_with_one_time_per_waypoint_takes_the_period():
    a = PathTask(PLANAR, times=[0.5, 0.9, 1.6, 2.0], period=2.2)
    t = np.linspace(0, 3, 11)
    np.testing.assert_allclose(a.position(t), CASES["closed-2d-times"].position(t), atol=1e-14)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(points=[[0, 0], [1, np.nan], [1, 1]], period=1.0), "finite; row 1"),
        (dict(points=[[0, 0], [1, 0], [1, 0], [0, 1]], period=1.0), "waypoints 1 and 2 are equal"),
        (dict(points=np.zeros((4, 4)), period=1.0), r"shape \(K, 2\) or \(K, 3\)"),
        (dict(points=[1.0, 2.0, 3.0], period=1.0), r"shape \(K, 2\) or \(K, 3\)"),
        (dict(points=[["a", 0], [1, 0], [0, 1]], period=1.0), "array of numbers"),
        (dict(points=[[0, 0], [1, 0]], period=1.0), "closed path needs at least 3"),
        (dict(points=[[0, 0]], period=1.0, closed=False), "open path needs at least 2"),
        (dict(points=[[0, 0], [1, 0], [0, 0]], period=1.0), "at least 3 distinct"),
        (dict(points=PLANAR), "period .* is required"),
        (dict(points=PLANAR, period=0.0), "period must be > 0"),
        (dict(points=PLANAR, times=[0, 1, 1, 2, 3]), "strictly increasing; times\\[1\\]"),
        (dict(points=PLANAR, times=[0, 1, 2]), "4 or 5 entries for 4 waypoints"),
        (dict(points=PLANAR, times=[0, 1, 2, 3], closed=False, period=2.0), "disagrees with the duration 3"),
        (dict(points=PLANAR, times=[0, 1, 2, 3]), "needs period"),
        (dict(points=PLANAR, times=[0, 1, 2, 3], period=2.5), "too short"),
        (dict(points=PLANAR, times=[0, 1, np.inf, 3, 4]), "times must be finite"),
        (dict(points=PLANAR, period=1.0, speed_tolerance=0.0), "speed_tolerance must be > 0"),
    ],
)
def test_bad_waypoints_are_refused(kw, match):
    with pytest.raises(rr.InvalidProblemError, match=match):
        PathTask.from_waypoints(**kw)


def test_a_path_with_a_cusp_cannot_be_timed_by_arc_length():
    # a spline doubling back on itself: speed ~ 0 at the turn
    pts = [[0.0, 0.0], [1.0, 0.0], [1e-9, 0.0]]
    with pytest.raises(rr.InvalidProblemError, match="nearly stops between waypoints 0 and 1"):
        PathTask(pts, period=1.0, closed=False)
    assert PathTask(pts, times=[0, 1, 2], closed=False).length > 1.9  # timed, it may stop


# -- orientations ---------------------------------------------------------------------


def _rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _orientations():
    rng = np.random.default_rng(7)
    return np.array([_rot(rng.standard_normal(3), rng.uniform(0, 2)) for _ in SPATIAL])


def _vee(S):
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


@pytest.mark.parametrize("closed", [True, False])
def test_orientations_give_a_pose_task_through_them(closed):
    Rs = _orientations()
    task = PathTask.from_waypoints(SPATIAL, 3.0, closed=closed, orientations=Rs)
    assert isinstance(task, rr.PoseTask) and isinstance(task.translation, PathTask)
    assert task.dim == 6 and task.period == (3.0 if closed else None)
    path = task.translation
    for k, R in enumerate(Rs):
        np.testing.assert_allclose(task.rotation(path.knot_times[k]), R, atol=1e-12)
    for t in np.linspace(-1, 7, 97):
        R = task.rotation(t)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)
    if closed:
        for t in np.linspace(0, 3, 7):
            np.testing.assert_allclose(task.rotation(t + 3.0), task.rotation(t), atol=1e-12)
        np.testing.assert_allclose(task.rotation(_left(3.0)), Rs[0], atol=1e-12)
    # the angular velocity (rows 4-6 of ẋ) is vee(Ṙ Rᵀ), checked by finite differences
    eps = 1e-6
    for t in [0.1, 0.77, 1.5, 2.9]:
        dR = (task.rotation(t + eps) - task.rotation(t - eps)) / (2 * eps)
        np.testing.assert_allclose(task.velocity(t)[3:], _vee(dR @ task.rotation(t).T), atol=1e-7)
        np.testing.assert_allclose(task.velocity(t)[:3], path.velocity(t), atol=1e-15)


def test_quaternions_and_matrices_give_the_same_rotation():
    Rs = _orientations()
    a = PathTask.from_waypoints(SPATIAL, 3.0, orientations=Rs)
    q = a.translation.quaternions * np.array([[1], [-1], [1], [-1], [1]])  # any sign, any norm
    b = PathTask.from_waypoints(SPATIAL, 3.0, orientations=2.0 * q)
    for t in np.linspace(0, 3, 13):
        np.testing.assert_allclose(a.rotation(t), b.rotation(t), atol=1e-14)


def test_a_full_turn_around_the_loop_is_smooth_at_the_wrap():
    # the quaternions come back as -q0 after one turn about z: the spline is antiperiodic
    pts = np.array([[0.5, 0.0, 0.3], [0.0, 0.5, 0.3], [-0.5, 0.0, 0.3], [0.0, -0.5, 0.3]])
    Rs = [_rot([0, 0, 1], a) for a in np.arange(4) * np.pi / 2]
    task = PathTask.from_waypoints(pts, 2.0, orientations=Rs)
    np.testing.assert_allclose(task.rotation(_left(2.0)), task.rotation(0.0), atol=1e-12)
    np.testing.assert_allclose(task.velocity(_left(2.0)), task.velocity(0.0), atol=1e-9)
    # and it turns the right way: the mean angular velocity is one turn per period about +z
    t = np.linspace(0, 2, 401)
    w = task.velocity(t)[:, 3:]
    assert _trapezoid(w[:, 2], t) == pytest.approx(2 * np.pi, rel=1e-3)


@pytest.mark.parametrize(
    ("points", "orientations", "match"),
    [
        (PLANAR, np.tile(np.eye(3), (4, 1, 1)), "3-D waypoints"),
        (SPATIAL, np.tile(np.eye(3), (4, 1, 1)), r"shape \(5, 3, 3\)"),
        (SPATIAL, np.tile(2 * np.eye(3), (5, 1, 1)), r"orientations\[0\] is not a rotation"),
        (SPATIAL, np.tile(np.diag([1.0, 1, -1]), (5, 1, 1)), "not a rotation"),
        (SPATIAL, np.zeros((5, 4)), "zero quaternion"),
        (SPATIAL, np.full((5, 4), np.nan), "finite"),
    ],
)
def test_bad_orientations_are_refused(points, orientations, match):
    with pytest.raises(rr.InvalidProblemError, match=match):
        PathTask.from_waypoints(points, 1.0, orientations=orientations)


# -- CSV ------------------------------------------------------------------------------


def test_csv_round_trip(tmp_path):
    f = tmp_path / "loop.csv"
    np.savetxt(f, SPATIAL, delimiter=",", header="x,y,z", comments="")
    task = PathTask.from_csv(f, period=3.0)
    assert task.name == "loop"
    t = np.linspace(0, 3, 17)
    np.testing.assert_array_equal(task.position(t), CASES["closed-3d-arc"].position(t))
    # no header: 2 columns are x, y; comments and blank lines are skipped; another delimiter
    g = tmp_path / "plain.txt"
    g.write_text("# a path\n\n" + "\n".join(f"{float(x)!r};{float(y)!r}" for x, y in PLANAR) + "\n")
    np.testing.assert_array_equal(
        PathTask.from_csv(g, period=2.0, delimiter=";").position(t), CASES["closed-2d-arc"].position(t)
    )


def test_csv_with_times_and_quaternions(tmp_path):
    times = [0.5, 0.9, 1.6, 2.0, 2.7]
    f = tmp_path / "timed.csv"
    rows = np.c_[times, np.vstack([PLANAR, PLANAR[:1]])]  # the last row returns to the start
    np.savetxt(f, rows[:, [1, 0, 2]], delimiter=",", header="X, t, y", comments="")
    task = PathTask.from_csv(f)
    t = np.linspace(0, 3, 17)
    np.testing.assert_allclose(task.position(t), CASES["closed-2d-times"].position(t), atol=1e-15)
    Rs = _orientations()
    ref = PathTask.from_waypoints(SPATIAL, 3.0, orientations=Rs)
    g = tmp_path / "pose.csv"
    np.savetxt(
        g, np.c_[SPATIAL, ref.translation.quaternions], delimiter=",", header="x,y,z,qw,qx,qy,qz", comments=""
    )
    pose = PathTask.from_csv(g, period=3.0)
    assert isinstance(pose, rr.PoseTask)
    for s in t:
        np.testing.assert_allclose(pose.rotation(s), ref.rotation(s), atol=1e-14)
    h = tmp_path / "cols.csv"
    np.savetxt(h, np.c_[PLANAR[:, 1], PLANAR[:, 0]], delimiter=",")
    swapped = PathTask.from_csv(h, period=2.0, columns=["y", "x"])
    np.testing.assert_array_equal(swapped.position(t), CASES["closed-2d-arc"].position(t))


@pytest.mark.parametrize(
    ("text", "kw", "match"),
    [
        ("x,y\n0,0\n1,zero\n0,1\n", {}, "line 3, column 'y': 'zero' is not a finite number"),
        ("x,y\n0,0\n1,nan\n0,1\n", {}, "line 3, column 'y': 'nan'"),
        ("x,y\n0,0\n1,0,2\n0,1\n", {}, "line 3: 3 cells, expected 2"),
        ("x,y,w\n0,0,1\n", {}, "unknown column 'w'"),
        ("x,x\n0,0\n", {}, "appears twice"),
        ("x,z\n0,0\n", {}, "x and y are required"),
        ("x,y,z,qw\n0,0,0,1\n", {}, "all of qw, qx, qy, qz"),
        ("1,2,3,4\n", {}, "4 columns and no header"),
        ("# nothing\n\n", {}, "no data rows"),
        ("x,y\n", {}, "header but no data rows"),
    ],
)
def test_bad_csv_files_are_refused(tmp_path, text, kw, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(rr.FileFormatError, match=match):
        PathTask.from_csv(f, period=1.0, **kw)


def test_missing_csv_file(tmp_path):
    with pytest.raises(rr.FileFormatError, match="no such file"):
        PathTask.from_csv(tmp_path / "none.csv", period=1.0)


def test_csv_closed_with_times_needs_the_return(tmp_path):
    f = tmp_path / "t.csv"
    np.savetxt(f, np.c_[[0, 1, 2, 3], PLANAR], delimiter=",", header="t,x,y", comments="")
    with pytest.raises(rr.InvalidProblemError, match="needs period"):
        PathTask.from_csv(f)
    assert PathTask.from_csv(f, period=4.0).period == 4.0


# -- grid check -----------------------------------------------------------------------


def test_check_grid_on_a_four_point_loop():
    # measured drift estimates (sum of Simpson errors of ẋ): N=20: 1.5e-4, N=40: 9.7e-6,
    # N=80: 6.1e-7, against a tolerance of 1e-5 × length = 3.9e-5
    task = PathTask(SQUARE, period=2.0)
    coarse = task.check_grid(0.0, 2.0, 20)
    assert len(coarse) == 1 and "integration error" in coarse[0] and "N >= 29" in coarse[0]
    assert task.check_grid(0.0, 2.0, 40) == []
    assert task.check_grid(0.0, 2.0, 80) == []
    assert task.check_grid(0.0, 2.0, 80, tolerance=1e-7) != []
    # the same square timed by times that fall on the grid: Simpson is exact on cubics
    timed = PathTask(SQUARE, times=[0, 0.5, 1.0, 1.5, 2.0])
    assert timed.check_grid(0.0, 2.0, 20, tolerance=1e-12) == []


def test_check_grid_reports_segments_shorter_than_two_intervals():
    a = np.linspace(0, 2 * np.pi, 25)[:-1]
    noisy = np.c_[1.2 + 0.6 * np.cos(a), 0.6 * np.sin(a)] + 0.01 * np.random.default_rng(0).normal(
        size=(24, 2)
    )
    task = PathTask(noisy, period=2.0)
    msgs = task.check_grid(0.0, 2.0, 28)
    assert any("24 path segment(s) last less than 2 control intervals" in m for m in msgs)
    assert any("integration error" in m for m in msgs)
    assert not any("segment" in m for m in task.check_grid(0.0, 2.0, 112))
    # several cycles: every repetition of a segment counts
    assert any("segment" in m for m in task.check_grid(2.0, 6.0, 56))


@pytest.mark.parametrize(
    ("args", "match"), [((1.0, 1.0, 10), "tf must be > t0"), ((0.0, 1.0, 0), "N must be an integer")]
)
def test_check_grid_bad_arguments(args, match):
    with pytest.raises(rr.InvalidProblemError, match=match):
        CASES["closed-2d-arc"].check_grid(*args)


# -- end to end -----------------------------------------------------------------------


def _start_pose(arm, x0, theta):
    for _ in range(30):  # Gauss-Newton on f(θ) = x0
        theta = theta + np.linalg.pinv(arm.jacobian(theta)) @ (x0 - arm.forward_kinematics(theta))
    return theta


def test_a_planar_arm_follows_a_waypoint_loop():
    arm = rr.PlanarArm([1.0, 0.8, 0.6])
    task = PathTask.from_waypoints(PLANAR, period=2.0)
    theta0 = _start_pose(arm, task.position(0.0), np.array([0.3, 0.5, 0.4]))
    assert np.linalg.norm(arm.forward_kinematics(theta0) - PLANAR[0]) < 1e-12
    problem = rr.Problem(arm, task, theta0=theta0, tf=task.period, N=40)
    sol = rr.solve_direct(problem)
    assert sol.success
    # measured: tracking error 1.8e-5, periodicity error 1.1e-4 [rad]
    assert sol.tracking_error < 1e-4
    assert sol.periodicity_error < 1e-3


# -- large paths: O(K) spline solve, binary-search selection, size limit -------------------


def _dense_spline(h, y, closed, sign=1.0):
    """The spline's second derivatives by a dense K x K solve (the reference for cubic_spline)."""
    n, d = h.size, y.shape[1]
    slope = (y[1:] - y[:-1]) / h[:, None]
    M = np.zeros((n + 1, d))
    if closed:
        A, rhs = np.zeros((n, n)), np.zeros((n, d))
        for i in range(n):
            hp, hn = h[i - 1], h[i]
            A[i, i] += 2 * (hp + hn)
            A[i, i - 1 if i > 0 else n - 1] += hp * (1.0 if i > 0 else sign)
            A[i, i + 1 if i < n - 1 else 0] += hn * (1.0 if i < n - 1 else sign)
            rhs[i] = 6 * (slope[i] - slope[i - 1] * (1.0 if i > 0 else sign))
        M[:n] = np.linalg.solve(A, rhs)
        M[n] = sign * M[0]
    elif n > 1:
        A = np.diag(2 * (h[:-1] + h[1:])) + np.diag(h[1:-1], 1) + np.diag(h[1:-1], -1)
        M[1:n] = np.linalg.solve(A, 6 * (slope[1:] - slope[:-1]))
    hh = h[:, None]
    b = slope - hh * (2 * M[:-1] + M[1:]) / 6
    return np.stack([y[:-1], b, M[:-1] / 2, (M[1:] - M[:-1]) / (6 * hh)], axis=1)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_spline_coefficients_match_the_dense_solve(sign):
    rng = np.random.default_rng(11)
    noisy = np.c_[np.cos(np.arange(24) / 4), np.sin(np.arange(24) / 4)] + 0.01 * rng.normal(size=(24, 2))
    for points in (PLANAR, SPATIAL, SQUARE, noisy, rng.normal(size=(3, 4)), rng.normal(size=(2, 3))):
        for closed in (True, False) if len(points) >= 3 else (False,):
            Y = np.vstack([points, sign * points[:1]]) if closed else points
            h = np.linalg.norm(np.diff(Y, axis=0), axis=1) * rng.uniform(0.5, 2, len(Y) - 1)
            got = splines.cubic_spline(h, Y, closed, sign if closed else 1.0)
            want = _dense_spline(h, Y, closed, sign if closed else 1.0)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_search_selects_the_same_rows_as_the_tree(monkeypatch):
    rng = np.random.default_rng(5)
    starts = np.cumsum(rng.uniform(1e-3, 1.0, 300)) - 7.0
    rows = rng.normal(size=(300, 5))
    tau = ca.SX.sym("tau")
    picks = {}
    for limit in (10**9, 0):  # always the tree, always the search
        monkeypatch.setattr(splines, "_TREE_ROWS", limit)
        picks[limit] = ca.Function("f", [tau], [splines.select(tau, starts, rows)])
    t = np.r_[
        starts, _left(starts), np.nextafter(starts, np.inf), rng.uniform(starts[0] - 5, starts[-1] + 5, 500)
    ]
    a = np.array(picks[10**9].map(t.size)(t)).T
    b = np.array(picks[0].map(t.size)(t)).T
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a[:300], rows)  # at its start, a row is chosen
    np.testing.assert_array_equal(a[301:600], rows[:-1])  # just before it, the row before
    np.testing.assert_array_equal(a[300], rows[0])  # before the first start: the first row


def test_a_dense_loop_builds_and_passes_through_its_waypoints():
    K = 5000  # measured (2 shared cores): 0.3 s to build; 10^5 waypoints take 4-5 s
    a = np.linspace(0, 2 * np.pi, K, endpoint=False)
    pts = np.c_[1.2 + 0.6 * np.cos(a), 0.6 * np.sin(a) * (1 + 0.2 * np.cos(3 * a))]
    task = PathTask(pts, period=2.0)
    k = np.r_[0:K:97, K - 1]
    np.testing.assert_allclose(task.position(task.knot_times[k]), pts[k], rtol=0, atol=1e-12)
    np.testing.assert_allclose(task.position(task.knot_times[k] + 2.0), pts[k], rtol=0, atol=1e-12)
    t = np.linspace(0, 2, 2001)
    assert np.abs(np.linalg.norm(task.velocity(t), axis=1) / task.speed - 1).max() <= 1e-6


def test_too_many_waypoints_are_refused_before_any_work(tmp_path, monkeypatch):
    from redres.model.tasks import waypoints as paths  # where the waypoint limit lives

    big = paths.MAX_WAYPOINTS + 1
    with pytest.raises(rr.InvalidProblemError, match=rf"{big} waypoints are more .*at most {big - 1}.* GB"):
        PathTask(np.zeros((big, 2)), period=1.0)
    monkeypatch.setattr(paths, "MAX_WAYPOINTS", 100)
    f = tmp_path / "huge.csv"
    f.write_text("x,y\n" + "0,1\n1,x\n" * 51)  # refused before the cells are read
    with pytest.raises(rr.InvalidProblemError, match=r"102 waypoints are more .*at most 100"):
        PathTask.from_csv(f, period=1.0)


# -- CSV dialects ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "text", "kw"),
    [
        ("spaces", "x y\n{rows}", {}),
        ("spaces-no-header", "{rows}", {}),
        ("tabs", "x\ty\n{rows}", {}),
        ("trailing-comma", "x,y,\n{rows}", {}),
        ("bom", "\ufeffx,y\n{rows}", {}),
        ("semicolons", "x;y\n{rows}", {}),
        ("explicit-whitespace", "  x   y  \n{rows}", {"delimiter": "whitespace"}),
    ],
)
def test_csv_dialects_give_the_same_path(tmp_path, name, text, kw):
    sep = {"spaces": "  ", "spaces-no-header": " ", "tabs": "\t", "trailing-comma": ",", "bom": ","}.get(name)
    sep = sep or {"semicolons": ";", "explicit-whitespace": " \t "}[name]
    end = "," if name == "trailing-comma" else ("\t" if name == "tabs" else "")
    rows = "".join(f"{x:.17g}{sep}{y:.17g}{end}\n" for x, y in PLANAR)
    f = tmp_path / f"{name}.csv"
    f.write_bytes(text.format(rows=rows).encode("utf-8"))
    t = np.linspace(0, 2, 17)
    np.testing.assert_array_equal(
        PathTask.from_csv(f, period=2.0, **kw).position(t), CASES["closed-2d-arc"].position(t)
    )


def test_a_wrong_delimiter_is_named_in_the_message(tmp_path):
    f = tmp_path / "spaces.csv"
    f.write_text("".join(f"{x:.6f} {y:.6f}\n" for x, y in PLANAR))
    with pytest.raises(
        rr.FileFormatError,
        match=r"unknown column '2.000000 0.500000' \(cells split at commas; pass delimiter=",
    ):
        PathTask.from_csv(f, period=2.0, delimiter=",")  # the first row, one cell, taken for a header
    g = tmp_path / "spaces-header.csv"
    g.write_text("x y\n" + "".join(f"{x:.6f} {y:.6f}\n" for x, y in PLANAR))
    with pytest.raises(
        rr.FileFormatError, match=r"unknown column 'x y' \(cells split at commas; pass delimiter="
    ):
        PathTask.from_csv(g, period=2.0, delimiter=",")
    h = tmp_path / "one-column.csv"
    h.write_text("1.5\n0.3\n")
    with pytest.raises(rr.FileFormatError, match=r"cannot tell how the cells are separated.*pass delimiter="):
        PathTask.from_csv(h, period=2.0)
    for bad in (",,", "\n", '"', 3):
        with pytest.raises(rr.InvalidProblemError, match="delimiter must be None"):
            PathTask.from_csv(g, period=2.0, delimiter=bad)


# -- corners="blend": straight edges with C² blends ------------------------------------------

W, H, ORIGIN, R = 0.6, 0.4, np.array([0.9, -0.2]), 0.05
RECTANGLE = ORIGIN + np.array([[0, 0], [W, 0], [W, H], [0, H]])


def _edge_deviation(X):
    """Distance of each point (P, 2) to the nearest side line of RECTANGLE."""
    x, y = (X - ORIGIN).T
    return np.minimum.reduce([np.abs(y), np.abs(x - W), np.abs(y - H), np.abs(x)])


@pytest.mark.parametrize("midpoints", [False, True])
def test_a_blended_rectangle_is_a_rectangle(midpoints):
    pts = RECTANGLE
    if midpoints:  # 8 waypoints, the edge midpoints among them: a spline makes an oval of these
        pts = np.empty((8, 2))
        pts[0::2], pts[1::2] = RECTANGLE, (RECTANGLE + np.roll(RECTANGLE, -1, axis=0)) / 2
        oval = PathTask(pts, period=4.0).position(np.linspace(0, 4, 4001))
        assert _edge_deviation(oval).max() > 0.01  # measured 0.026
    task = PathTask.from_waypoints(pts, period=4.0, corners="blend", blend_radius=R)
    t = np.linspace(0, 4, 40001)  # a sample every 5e-5 length units
    X = task.position(t)
    to_corner = np.linalg.norm(X[:, None, :] - RECTANGLE[None], axis=2).min(axis=1)
    outside = to_corner > R * (1 + 1e-9)
    assert outside.mean() > 0.7
    assert _edge_deviation(X[outside]).max() <= 1e-6  # measured 2.2e-16
    assert to_corner.max() <= W  # and inside the blends:
    assert to_corner[~outside].max() <= R
    # each corner's blend passes 17 sqrt(2)/64 r = 0.376 r from it, at the corner's time
    for k in range(0, len(pts), 2 if midpoints else 1):
        x = task.position(task.knot_times[k])
        assert np.linalg.norm(x - pts[k]) == pytest.approx(17 * np.sqrt(2) / 64 * R, rel=1e-9)
    assert np.abs(np.linalg.norm(task.velocity(t), axis=1) / task.speed - 1).max() <= 1e-6
    assert task.corners == "blend" and task.period == 4.0
    assert task.length == pytest.approx(2 * (W + H) - 8 * R + 4 * _blend_length(R), rel=1e-12)


def _blend_length(r):
    """Arc length of the 90° blend by dense quadrature of its Bezier curve (independent of redres)."""
    from math import comb

    u = np.linspace(0, 1, 200001)
    ctrl = np.array([[-r, 0], [-0.7 * r, 0], [-0.4 * r, 0], [0, 0.4 * r], [0, 0.7 * r], [0, r]])
    d = 5 * np.diff(ctrl, axis=0)
    speed = np.linalg.norm(
        sum(comb(4, i) * u[:, None] ** i * (1 - u[:, None]) ** (4 - i) * d[i] for i in range(5)), axis=1
    )
    return _trapezoid(speed, u)


def test_a_blended_path_is_c2_where_blends_meet_edges():
    task = PathTask.from_waypoints(RECTANGLE, period=4.0, corners="blend", blend_radius=R)
    acc = _acceleration(task)
    t = ca.SX.sym("t")
    jerk = ca.Function("j", [t], [ca.jacobian(acc(t), t)])
    half = _blend_length(R) / 2 / task.speed  # the time from a blend's middle to its ends
    joins = np.sort(np.r_[task.knot_times[:4] + half, task.knot_times[1:5] - half])
    jumps = []
    for tj in joins:  # 1e-9 s either side (the joins' times are known to rounding only)
        a, b = tj - 1e-9, tj + 1e-9
        np.testing.assert_allclose(task.position(a), task.position(b), rtol=0, atol=1e-9)
        np.testing.assert_allclose(task.velocity(a), task.velocity(b), rtol=0, atol=1e-7)
        np.testing.assert_allclose(np.array(acc(a)), np.array(acc(b)), rtol=0, atol=1e-5)
        jumps.append(np.abs(np.array(jerk(a)) - np.array(jerk(b))).max())
    assert min(jumps) > 100.0  # the jerk does jump there (measured 316): these are the joins
    # on the edges the acceleration is zero, in the blends at most 1.17 v²/r (a circular arc: v²/r)
    a = np.array(acc.map(4001)(np.linspace(0, 4, 4001))).T
    assert np.linalg.norm(a, axis=1).max() == pytest.approx(1.17 * task.speed**2 / R, rel=0.02)


def test_an_open_blended_path_starts_and_ends_at_its_end_points():
    pts = np.array([[0.0, 0.0, 0.3], [0.4, 0.0, 0.3], [0.4, 0.3, 0.3], [0.8, 0.3, 0.5]])
    task = PathTask.from_waypoints(pts, period=2.0, closed=False, corners="blend", blend_radius=0.1)
    assert task.period is None and task.duration == 2.0
    np.testing.assert_allclose(task.position(0.0), pts[0], atol=1e-15)
    np.testing.assert_allclose(task.position(2.0), pts[-1], atol=1e-14)
    e0 = (pts[1] - pts[0]) / np.linalg.norm(pts[1] - pts[0])
    np.testing.assert_allclose(task.velocity(0.0), task.speed * e0, atol=1e-9)
    t = np.linspace(0, 2, 20001)
    X = task.position(t)
    far = np.linalg.norm(X[:, None, :] - pts[None, 1:3], axis=2).min(axis=1) > 0.1 * (1 + 1e-9)
    seg = [(pts[k], pts[k + 1]) for k in range(3)]

    def to_polyline(x):
        return min(np.linalg.norm(np.cross(x - a, (b - a) / np.linalg.norm(b - a))) for a, b in seg)

    assert max(to_polyline(x) for x in X[far][::20]) <= 1e-6


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        (dict(corners="blend"), "needs blend_radius"),
        (dict(corners="blend", blend_radius=0.0), "blend_radius must be > 0"),
        (
            dict(corners="blend", blend_radius=0.21),
            r"at most half of the edge from waypoint 1 to 2 \(length 0.4\), i.e. <= 0.2",
        ),
        (dict(corners="round"), "unknown corners 'round'; choose one of: spline, blend"),
        (dict(blend_radius=0.1), "blend_radius is for corners='blend'"),
    ],
)
def test_bad_blends_are_refused(kw, match):
    with pytest.raises(rr.InvalidProblemError, match=match):
        PathTask.from_waypoints(RECTANGLE, period=4.0, **kw)


def test_blends_are_refused_with_times_and_on_an_open_path_edge():
    with pytest.raises(rr.InvalidProblemError, match="timed by arc length: give period, not times"):
        PathTask(RECTANGLE, times=[0, 1, 2, 3, 4], corners="blend", blend_radius=0.05)
    # an open path's first edge holds one blend: all of it may be used, not more
    pts = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 1.0]])
    assert PathTask(pts, period=1.0, closed=False, corners="blend", blend_radius=0.1).length > 0.9
    with pytest.raises(rr.InvalidProblemError, match=r"at most the edge from waypoint 0 to 1"):
        PathTask(pts, period=1.0, closed=False, corners="blend", blend_radius=0.11)
    with pytest.raises(rr.InvalidProblemError, match="nearly stops in the blend at waypoint 1"):
        PathTask(
            [[0.0, 0.0], [1.0, 0.0], [0.0, 1e-9]], period=1.0, closed=False, corners="blend", blend_radius=0.5
        )


def test_a_planar_arm_follows_a_blended_rectangle():
    arm = rr.PlanarArm([1.0, 0.8, 0.6])
    task = PathTask.from_waypoints(RECTANGLE, period=4.0, corners="blend", blend_radius=0.1)
    theta0 = _start_pose(arm, task.position(0.0), np.array([-0.3, 0.9, 0.9]))
    coarse = task.check_grid(0.0, 4.0, 80)  # drift 9.0e-5 against 1.8e-5: N >= 136 advised
    assert len(coarse) == 1 and "N >= 136 (the estimate falls as h^3)" in coarse[0]
    assert task.check_grid(0.0, 4.0, 160) == []  # drift 1.5e-5
    sol = rr.solve_direct(rr.Problem(arm, task, theta0=theta0, tf=4.0, N=80))
    assert sol.success and sol.tracking_error < 1e-4  # measured 2.1e-5 (4.9e-6 at N = 160)


def test_a_blended_path_takes_orientations_at_the_middle_of_its_blends():
    square = np.array([[0.5, -0.1, 0.3], [0.5, 0.1, 0.3], [0.5, 0.1, 0.5], [0.5, -0.1, 0.5]])
    Rs = [_rot([1.0, 0.0, 0.0], a) for a in (0.0, 0.3, 0.6, 0.3)]
    task = PathTask.from_waypoints(square, 2.0, orientations=Rs, corners="blend", blend_radius=0.03)
    assert isinstance(task, rr.PoseTask) and "corners='blend'" in repr(task)
    for k, R in enumerate(Rs):
        np.testing.assert_allclose(task.rotation(task.translation.knot_times[k]), R, atol=1e-12)
