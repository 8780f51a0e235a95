import numpy as np
import pytest

import redres as rr
from redres.examples import PAPER_THETA0


def test_paper_problem_has_the_papers_numbers(paper_con, paper_free):
    p = paper_con
    assert p.N == 100 and (p.t0, p.tf) == (0.0, 1.0) and p.boundary == "periodic-positions"
    np.testing.assert_array_equal(p.robot.link_lengths, [3.0, 2.5, 2.0])
    np.testing.assert_array_equal(p.W, np.eye(3))
    assert p.k_h == 1.0
    np.testing.assert_array_equal(p.joint_limits[1], [1.7, 2.1, 2.1])
    np.testing.assert_array_equal(p.velocity_limits[0], [-2.0] * 3)
    assert p.state_constraint_names[-1] == "r7" and len(p.state_constraint_names) == 7
    np.testing.assert_array_equal(p.phi, [100.0] * 7)
    np.testing.assert_array_equal(p.K_t, [100.0] * 6)
    np.testing.assert_array_equal(p.K_f, [1000.0] * 3)
    assert p.k_f == 1000.0
    assert not paper_free.has_state_penalty and not paper_free.has_velocity_penalty
    assert paper_free.joint_limits is not None  # kept for reporting


def test_paper_theta0_is_projected_onto_the_task_start(paper_con):
    p = paper_con
    np.testing.assert_array_equal(p.theta0_given, PAPER_THETA0)
    assert np.linalg.norm(p.robot.forward_kinematics(p.theta0_given) - [2.0, 0.0]) > 1e-4
    assert np.linalg.norm(p.robot.forward_kinematics(p.theta0) - [2.0, 0.0]) < 1e-9
    assert np.linalg.norm(p.theta0 - p.theta0_given) < 1e-3  # a minimum-norm correction


def test_obstacle_is_eq_38(paper_con):
    th = np.array([-0.7, 0.9, 0.3])
    r = float(paper_con.model.r(th)[-1])
    x = 3 * np.cos(th[0]) + 2.5 * np.cos(th[0] + th[1])
    y = 3 * np.sin(th[0]) + 2.5 * np.sin(th[0] + th[1])
    assert r == pytest.approx(-((x - 4.3) ** 2) - (y + 3.0) ** 2 + 2, abs=1e-12)


def test_replace_gives_a_new_validated_problem(paper_con):
    q = paper_con.replace(N=50)
    assert q.N == 50 and paper_con.N == 100 and q is not paper_con
    assert q.model is not paper_con.model and q.model is q.model  # built once per problem
    with pytest.raises(rr.InvalidProblemError, match="no field"):
        paper_con.replace(Nx=3)
    with pytest.raises(rr.InvalidProblemError, match="N must be"):
        paper_con.replace(N=0)


def test_problem_is_immutable(paper_con):
    with pytest.raises(AttributeError):
        paper_con.N = 3
    with pytest.raises(ValueError):
        paper_con.theta0[0] = 1.0


BAD = [
    (dict(theta0=[0.1, 0.2]), "theta0 must have length 3"),
    (dict(velocity_weight=np.eye(2)), "must be 3x3"),
    (dict(velocity_weight=np.array([[1, 0.5, 0], [0, 1, 0], [0, 0, 1]])), "symmetric"),
    (dict(velocity_weight=-np.eye(3)), "positive definite"),
    (dict(pose_weight=-1.0), r"pose_weight \(k_h\) must be >= 0, got -1.0"),
    (dict(pose_weight=np.inf), "finite"),
    (dict(state_penalty_weights=-1.0), "phi"),
    (dict(velocity_penalty_weights=[1.0] * 5), "length 6"),
    (dict(periodic_weights=np.nan), "K_f"),
    (dict(state_terminal_weight=-2), "k_f"),
    (dict(joint_limits=([1.0, 0, 0], [0.0, 1, 1])), "lower limit above upper limit for joint 1"),
    (dict(velocity_limits=(2.0, -2.0)), "lower limit above upper"),
    (dict(N=0), "N must be an integer >= 1"),
    (dict(N=2.5), "N must be an integer"),
    (dict(tf=0.0), "tf must be > t0"),
    (
        dict(boundary="cyclic"),
        "unknown boundary 'cyclic'; choose one of: periodic, periodic-positions, natural",
    ),
    (dict(task=rr.Task(lambda t: t * 2)), "task dimension 1 does not match"),
    (dict(obstacles=(rr.SphereObstacle((0, 0), 1.0, point="wrist"),)), "no point 'wrist'"),
    (dict(obstacles=(rr.SphereObstacle((0, 0, 0), 1.0, point="ee"),)), "coordinates"),
    (dict(theta0=[0.0, 0.0, 0.0]), "end effector .* from the task start"),
    (dict(tf=0.5), "closed task"),
    (dict(substeps=0), "substeps"),
]


@pytest.mark.parametrize(("changes", "message"), BAD, ids=[m for _, m in BAD])
def test_bad_input_is_refused_when_the_problem_is_made(changes, message):
    with pytest.raises(rr.InvalidProblemError, match=message) as info:
        rr.examples.paper_problem(**changes)
    assert isinstance(info.value, ValueError | KeyError)


def test_pose_error_carries_the_distance():
    with pytest.raises(rr.PoseError) as info:
        rr.examples.paper_problem(theta0=[0.0, 0.0, 0.0])
    assert info.value.distance == pytest.approx(5.5)


def test_natural_boundary_accepts_an_open_task():
    p = rr.examples.paper_problem(tf=0.5, boundary="natural")
    assert p.boundary == "natural"


def test_replace_with_other_obstacles_keeps_each_rows_weight():
    """Rows kept by name keep their φ, new rows get the problem's largest φ (a per-row φ of the
    old row count would not fit the new one)."""
    pb = rr.examples.paper_problem()
    w = pb.state_penalty_weights.copy()
    w[-1] = 7.0
    more = pb.replace(state_penalty_weights=w).replace(
        obstacles=[*pb.obstacles, rr.SphereObstacle((0.0, 5.0), 0.5, point="joint3", name="extra")]
    )
    assert more.state_constraint_names[-2:] == ("r7", "extra")
    np.testing.assert_array_equal(more.state_penalty_weights, [100.0] * 6 + [7.0, 100.0])
    arm = rr.examples.panda()
    plain = rr.Problem(arm, rr.examples.panda_problem().task, tf=2.0, N=8, theta0=rr.examples.PANDA_READY)
    cell = plain.replace(
        obstacles=[rr.HalfSpaceObstacle((0, 0, 1), 0.0, name="table")],
        capsules=[rr.Capsule("forearm", ("joint4", "joint5"), 0.06)],
    )
    assert cell.state_constraint_names[-1].startswith("table")
    assert len(cell.state_penalty_weights) == len(cell.state_constraint_names) == 2 * 7 + 1
