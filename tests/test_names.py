"""One name, one meaning: the spellings of redres 0.4 still work for one release and warn; the ball
against a point, a segment or the capsules is one obstacle; every obstacle draws itself (or is
refused by a figure, never drawn as a ball); 0.4's module paths of ``redres.model`` warn."""

import dataclasses
import warnings

import matplotlib

matplotlib.use("Agg")

import casadi as ca
import matplotlib.pyplot as plt
import numpy as np
import pytest

import redres as rr
from redres import plot
from redres.model.world import Drawing, Obstacle

SEGMENT = ("joint2", "joint3")


def _no_warning(fn):
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        return fn()


# -- the ball --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("old", "kwargs", "new"),
    [
        ("SphereObstacle", dict(point="link2_end"), dict(point="link2_end", name="obstacle@link2_end")),
        ("CircleObstacle", dict(point="joint3"), dict(point="joint3", name="obstacle@joint3")),
        ("SegmentObstacle", dict(points=SEGMENT), dict(points=SEGMENT, name="obstacle@joint2-joint3")),
    ],
)
def test_the_old_ball_names_warn_and_make_the_same_obstacle(old, kwargs, new):
    with pytest.warns(DeprecationWarning, match=f"{old}.* is now BallObstacle"):
        ob = getattr(rr, old)((4.3, -3.0), 1.2, **kwargs)
    same = _no_warning(lambda: rr.BallObstacle((4.3, -3.0), 1.2, **new))
    assert isinstance(ob, rr.BallObstacle) and ob.name == same.name and ob.robot_points == same.robot_points
    pb = rr.examples.paper_problem()
    a, b = pb.replace(obstacles=(ob,)), pb.replace(obstacles=(same,))
    assert a.fingerprint() == b.fingerprint() and a.describe()["obstacles"] == b.describe()["obstacles"]


def test_the_ball_against_a_point_keeps_the_papers_measure_and_its_04_description():
    pb = rr.examples.paper_problem()
    (r7,) = pb.obstacles
    assert isinstance(r7, rr.BallObstacle) and r7.paper_measure and r7.robot_points == ("link2_end",)
    assert pb.describe()["obstacles"] == [
        "SphereObstacle(center=[4.3, -3.0], radius=1.4142135623730951, point='link2_end')"
    ]
    th = ca.SX.sym("theta", 3)
    p = pb.robot.point("link2_end", np.asarray(pb.theta0))
    d = np.linalg.norm(p - np.array([4.3, -3.0]))
    r = ca.Function("r", [th], [r7.residual(pb.robot, th), r7.penetration(pb.robot, th)])(pb.theta0)
    assert float(r[0]) == pytest.approx(2.0 - d**2, abs=1e-12)  # R² − d²
    assert float(r[1]) == pytest.approx(np.sqrt(2.0) - d, abs=1e-12)  # R − d
    assert r7.pair_names(pb.robot) == ("point link2_end",) and r7.acts_on == "on link2_end"


def test_the_ball_against_the_capsules_is_a_solid_and_refuses_the_papers_measure():
    ball = rr.BallObstacle((0.5, 3.5), 0.4)
    assert isinstance(ball, rr.model.world.Solid) and not ball.paper_measure and ball.robot_points == ()
    assert (
        repr(ball) == "BallObstacle(center=array([0.5, 3.5]), radius=0.4, links=None, name='ball')"
    )  # 0.4's
    caps = (rr.Capsule("link3", ("joint3", "ee"), 0.15),)
    base = rr.examples.paper_problem()
    with pytest.raises(rr.InvalidProblemError, match="obstacle_penalty='depth'"):
        base.replace(obstacles=(ball,), capsules=caps)  # the presets use the paper's measure
    pb = base.replace(obstacles=(ball,), capsules=caps, obstacle_penalty="depth", self_collision=False)
    assert pb.state_constraint_names[-1] == "ball"
    with pytest.raises(rr.InvalidProblemError, match="not links and point"):
        rr.BallObstacle((0.0, 0.0), 1.0, links=("link3",), point="ee")


# -- the other names -------------------------------------------------------------------------------
def test_the_rollout_is_a_rollout_and_trajectory_warns():
    pb = rr.examples.paper_problem(N=10)
    v = np.zeros((pb.N + 1, 1))
    roll = pb.model.rollout(pb.theta0, v)
    assert isinstance(roll, rr.Rollout)
    with pytest.warns(DeprecationWarning, match="Trajectory is now redres.Rollout"):
        assert rr.Trajectory is rr.Rollout
    with pytest.warns(DeprecationWarning, match="Trajectory is now Rollout"):
        from redres.model.symbolic import Trajectory  # noqa: F401
    cost = pb.model.cost(pb.theta0, v)
    with pytest.warns(DeprecationWarning, match="Cost.trajectory is now Cost.rollout"):
        assert cost.trajectory is cost.rollout
    assert "Trajectory" not in rr.__all__


def test_one_spelling_per_penalty_weight_the_others_warn():
    pb = rr.examples.paper_problem()
    for symbol, name in [
        ("W", "velocity_weight"),
        ("k_h", "pose_weight"),
        ("phi", "state_penalty_weights"),
        ("K_t", "velocity_penalty_weights"),
        ("K_a", "acceleration_penalty_weights"),
        ("K_f", "periodic_weights"),
        ("K_r", "rate_periodic_weights"),
        ("k_f", "state_terminal_weight"),
    ]:
        with pytest.warns(DeprecationWarning, match=f"Problem.{symbol} is deprecated: read Problem.{name}"):
            assert np.array_equal(getattr(pb, symbol), getattr(pb, name))
    with pytest.warns(DeprecationWarning, match="redres.Penalties is deprecated"):
        group = rr.Penalties(state=50.0, terminal=10.0)
    with pytest.warns(DeprecationWarning, match=r"Problem\(penalties=...\) is deprecated"):
        grouped = rr.Problem(pb.robot, pb.task, theta0=pb.theta0, penalties=group)
    flat = _no_warning(
        lambda: rr.Problem(
            pb.robot, pb.task, theta0=pb.theta0, state_penalty_weights=50.0, state_terminal_weight=10.0
        )
    )
    assert grouped.fingerprint() == flat.fingerprint()
    with pytest.warns(DeprecationWarning, match="Problem.penalties is deprecated"):
        assert grouped.penalties.state is grouped.state_penalty_weights
    _no_warning(lambda: flat.replace(N=20))  # replace carries no deprecated group
    _no_warning(
        lambda: rr.Problem(pb.robot, pb.task, numerics=rr.Numerics(damping=0.01))
    )  # the other group stays


def test_the_obstacle_constraint_shim_is_gone():
    assert not hasattr(rr.Obstacle, "constraint")


def test_the_04_names_of_redres_model_warn_with_their_package():
    import redres.model as model

    with pytest.warns(DeprecationWarning, match=r"redres.model.Problem is now redres.model.problem.Problem"):
        assert model.Problem is rr.Problem
    with pytest.warns(DeprecationWarning, match=r"redres.model.BoxObstacle is now redres.model.world"):
        assert model.BoxObstacle is rr.BoxObstacle
    with pytest.raises(AttributeError):
        model.NoSuchName  # noqa: B018


def test_replace_with_a_new_start_pose_shares_the_model():
    pb = rr.examples.paper_problem()
    model = pb.model
    assert pb.replace(theta0=pb.theta0).model is model
    assert pb.replace(N=50).model is not model


# -- drawings --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("ob", "kind", "what"),
    [
        (rr.BallObstacle((0.0, 0.0, 1.0), 0.1), "ball", "ball"),
        (rr.BoxObstacle((0.5, 0.3, 0.2), (0.1, 0.1, 0.1)), "box", "faces"),
        (rr.CapsuleObstacle((0, 0, 0), (0, 0, 1), 0.1), "capsule obstacle", "lines"),
        (rr.HalfSpaceObstacle((0, 0, 1), 0.0), "half-space", "plane"),
        (rr.CylinderObstacle((0, 0, 0), (0, 0, 1), 0.1, 0.3), "cylinder", "faces"),
    ],
)
def test_every_shape_draws_itself(ob, kind, what):
    d = ob.drawing(3)
    assert d.kind == kind and bool(getattr(d, what))
    assert (d.bounds is None) == (what == "plane")
    assert rr.SelfCollision().drawing(3) == Drawing()  # the capsules are drawn with the arm


def _solution(pb):
    zeros = np.zeros((0, 0))
    theta = np.tile(pb.theta0, (pb.N + 1, 1))
    return rr.Solution(
        t=pb.t, theta=theta, penalty_state=zeros, u=zeros, v=zeros, cost=0.0, cost_terms={},
        converged=True, status="", message="", solver="test", problem=pb,
    )  # fmt: skip


@dataclasses.dataclass(frozen=True, eq=False)
class _Post(Obstacle):
    """An obstacle of a user's own against the end effector: a thin post, no drawing defined."""

    x: float
    name: str = "post"

    @property
    def robot_points(self):
        return ("ee",)

    def penetration(self, robot, theta, capsules=()):
        return 0.01 - ca.fabs(robot.point("ee", theta)[0] - self.x)


def test_an_obstacle_without_a_drawing_is_refused_by_a_figure_not_drawn_as_a_ball():
    pb = rr.examples.paper_problem(N=10).replace(obstacles=(_Post(3.0),), obstacle_penalty="depth")
    with pytest.raises(NotImplementedError, match=r"_Post 'post' has no drawing: define _Post\.drawing"):
        plot.plot_arm(_solution(pb), frames=2)
    plt.close("all")


def test_a_shape_of_ones_own_is_drawn_from_its_drawing():
    @dataclasses.dataclass(frozen=True, eq=False)
    class Line(_Post):
        def drawing(self, dim):
            return Drawing("post", lines=(np.array([[self.x, -4.0], [self.x, 4.0]]),))

    pb = rr.examples.paper_problem(N=10).replace(obstacles=(Line(3.0),), obstacle_penalty="depth")
    ax = plot.plot_arm(_solution(pb), frames=2).axes[0]
    (art,) = [c for c in ax.collections if c.get_gid() == "post"]
    np.testing.assert_allclose(art.get_segments()[0], [[3.0, -4.0], [3.0, 4.0]])
    assert art.get_label() == "obstacle post (on ee)"
    plt.close("all")
