import numpy as np
import pytest

import redres as rr
from redres.drivers.stage2.manifold import _wrap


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
        assert np.linalg.norm(_wrap(numeric.theta(a, b) - th)) < 1e-5
    # ... and every traced pose has analytic coordinates that reproduce it
    for th in numeric.components[0].poses[::7]:
        assert np.linalg.norm(_wrap(analytic.theta(*analytic.coordinates(th)) - th)) < 1e-9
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
