"""The broad phase of the obstacle pairs (redres.model.world.screening) and the screened solve
(redres.solvers.screening): the NLP holds the pairs its motions come near, the Solution is on the
whole problem, and it is the solve on every pair."""

from __future__ import annotations

import numpy as np
import pytest

import redres as rr
from redres.model.world.screening import pair_clearances, pair_rows, screened_problem


def _cell(**kw) -> rr.Problem:
    """A planar 4R with a capsule per link, a box near the elbow's way, one far off, and the
    self-collision of its capsules."""
    arm = rr.PlanarArm([1.0, 0.8, 0.6, 0.4], joint_limits=([-2.5] * 4, [2.5] * 4))
    task = rr.Circle(center=(1.4, 0.4), radius=0.3, period=2.0)
    ends = ["joint1", "joint2", "joint3", "joint4", "ee"]
    caps = tuple(rr.Capsule(f"link{i + 1}", (ends[i], ends[i + 1]), 0.05) for i in range(4))
    near = rr.BoxObstacle(center=(0.9, 1.05), half_extents=(0.15, 0.15), name="near")
    far = rr.BoxObstacle(center=(-2.5, -2.0), half_extents=(0.2, 0.2), name="far")
    return rr.Problem(arm, task, tf=2.0, N=24, obstacles=(near, far), capsules=caps, **kw)


@pytest.fixture(scope="module")
def cell():
    pb = _cell()
    return pb, rr.start_pose(pb, near=[0.3, 0.6, 0.6, 0.6])


def test_the_clearances_are_the_exact_distances_of_every_pair(cell):
    pb, q0 = cell
    rows = pair_rows(pb)
    assert len(rows) == sum(len(p) for p in pb.obstacle_pairs) == 4 + 4 + 3  # 2 boxes x 4, 3 self pairs
    d = pair_clearances(pb, np.array([q0, q0]))
    far = [di for (i, _), di in zip(rows, d, strict=True) if pb.obstacles[i].name == "far"]
    assert min(far) > 1.5  # the far box is meters away from every link
    # at one pose, the broad phase's distance of a box pair is the geometry's own distance
    link1 = pb.capsules[0]
    a, b = (np.asarray(p, float).ravel() for p in link1.ends(pb.robot, q0))
    exact = rr.model.world.geometry.capsule_box_distance(a, b, link1.radius, (0.9, 1.05), None, (0.15, 0.15))
    assert d[rows.index((0, "capsule link1"))] == pytest.approx(exact, abs=1e-12)


def test_the_screened_problem_keeps_the_chosen_pairs_and_their_weights(cell):
    pb, _ = cell
    weighted = pb.replace(state_penalty_weights=np.arange(1.0, 1.0 + len(pb.state_constraint_names)))
    keep = {(0, "capsule link2"), (0, "capsule link3"), (2, "capsules link1-link3")}
    sub = screened_problem(weighted, keep)
    assert [ob.name for ob in sub.obstacles] == ["near", "self_collision"]
    assert sub.obstacle_pairs == (("capsule link2", "capsule link3"), ("capsules link1-link3",))
    phi = dict(zip(weighted.state_constraint_names, weighted.state_penalty_weights, strict=True))
    for name, w in zip(sub.state_constraint_names, sub.state_penalty_weights, strict=True):
        assert w == phi.get(name, phi.get(f"{name} capsules link1-link3")), name
    assert screened_problem(pb, set(pair_rows(pb))) is pb  # every pair kept: the problem itself


def test_a_screened_solve_is_the_solve_on_every_pair(cell):
    pb, q0 = cell
    every = rr.solve_direct(pb, theta0=q0, pairs="all")
    screened = rr.solve_direct(pb, theta0=q0)
    info = screened.extras["screening"]
    assert info["of"] == 11 and info["pairs"] < 6  # the far box's pairs and most others left out
    assert screened.problem is pb  # the answer is on the whole problem
    assert screened.converged and every.converged
    assert screened.cost == pytest.approx(every.cost, rel=1e-6)
    np.testing.assert_allclose(screened.theta, every.theta, atol=1e-5)
    assert screened.feasible == every.feasible
    assert [c.name for c in screened.verdict.checks] == [c.name for c in every.verdict.checks]


def test_a_screened_answer_is_judged_on_the_whole_problem_without_building_its_step(cell):
    _, q0 = cell
    fresh = _cell()  # nothing built on it yet
    sol = rr.solve_direct(fresh, theta0=q0)
    assert sol.problem is fresh and sol.extras["screening"]["pairs"] < 11
    assert len(sol.measurement.depth) == 11  # the verdict measured every pair
    assert "step" not in vars(fresh.model)  # the whole problem's step (every pair at every stage): not built
    # the pairs left out are clear by half the margin: the whole model's Q* of the answer is its own
    whole = fresh.model.cost(sol.theta[0], sol.v)
    assert whole.value == pytest.approx(sol.cost, rel=1e-12)
    np.testing.assert_allclose(whole.rollout.theta, sol.theta, atol=1e-12)


def test_a_pair_its_answer_comes_near_is_added_back(cell):
    pb, q0 = cell
    # a zero margin keeps only the pairs the initial motion penetrates; the answer then decides
    sol = rr.solve_direct(pb, theta0=q0, screen_margin=0.0)
    every = rr.solve_direct(pb, theta0=q0, pairs="all")
    assert sol.cost == pytest.approx(every.cost, rel=1e-5)
    d = pair_clearances(pb, sol.theta)
    assert d.min() > -2e-3  # no pair left out is penetrated


def test_bad_screening_options_are_refused_by_name(cell):
    pb, q0 = cell
    with pytest.raises(rr.InvalidOptionError, match="pairs"):
        rr.solve_direct(pb, theta0=q0, pairs="some")
    with pytest.raises(rr.InvalidOptionError, match="screen_margin"):
        rr.solve_direct(pb, theta0=q0, screen_margin=-0.1)


# -- pairs that no joint moves ----------------------------------------------------------------------
def _mounted(**table_options):
    arm = rr.PlanarArm([1.0, 0.8, 0.6, 0.4])
    caps = (
        rr.Capsule("base", ("joint1", "joint1"), 0.1),  # a ball at the base: no joint moves it
        rr.Capsule("link2", ("joint2", "joint3"), 0.05),
        rr.Capsule("link3", ("joint3", "joint4"), 0.05),
    )
    floor = rr.HalfSpaceObstacle((0.0, 1.0), -0.05, name="floor", **table_options)  # y <= -0.05
    task = rr.Circle(center=(1.4, 0.6), radius=0.3, period=2.0)
    return dict(robot=arm, task=task, tf=2.0, N=10, capsules=caps, obstacles=(floor,), self_collision=False)


def test_a_base_on_its_table_is_left_out_with_a_warning():
    with pytest.warns(rr.StaticContactWarning, match=r"floor overlaps capsule base by 0\.05 at every pose"):
        pb = rr.Problem(**_mounted())
    assert pb.obstacle_pairs == (("capsule link2", "capsule link3"),)
    assert pb.obstacles[0].links == ("link2", "link3")


def test_a_clear_static_pair_is_left_out_without_a_word():
    options = _mounted()
    options["obstacles"] = (rr.HalfSpaceObstacle((0.0, 1.0), -0.5, name="floor"),)  # 0.4 below the ball
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", rr.StaticContactWarning)
        pb = rr.Problem(**options)
    assert pb.obstacle_pairs == (("capsule link2", "capsule link3"),)


def test_a_named_static_capsule_that_overlaps_is_refused():
    with pytest.raises(rr.InvalidProblemError, match="leave base out of its links"):
        rr.Problem(**_mounted(links=("base", "link2")))


def test_a_search_compiles_and_ships_the_kernels_its_screened_solves_run_on(cell, monkeypatch):
    pb, _ = cell
    spec = rr.get_solver("direct")
    bare = spec.kernels_of(pb, {})
    assert bare.obstacle_pairs == () and bare.N == pb.N  # the problem without its pairs
    assert spec.kernels_of(pb, {}) is bare  # one per problem: the screened solves' own
    assert spec.kernels_of(pb, {"pairs": "all"}) is pb
    plain = rr.examples.paper_problem(N=24)
    assert spec.kernels_of(plain, {}) is plain  # nothing to screen
    from redres.drivers.stage2 import search as search_module

    ensured = []
    monkeypatch.setattr(search_module.kernels, "ensure_kernels", lambda p, mode, total: ensured.append(p))
    rr.search_initial_pose(pb, "grid", grid_points=2, finish=False, refine=False, progress=False)
    assert ensured == [bare]
