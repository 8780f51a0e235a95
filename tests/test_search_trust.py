"""A search's answer is the best it made, and a search says what it could not do.

The finish ranks its hard-constraint fallbacks by cost; a candidate the search made off the task
start is projected back or dropped, counted and reported; a search whose count does not resolve
its answer says so, and the default counts reach the dense searches' optimum (issue 30, items 3
and 10).
"""

import re
import warnings

import numpy as np
import pytest

import redres as rr
from redres.drivers.stage2 import runner
from redres.drivers.stage2.checkpoint import Evaluation
from redres.drivers.stage2.resolution import half_lattice, half_sequence
from redres.examples import paper_problem, planar_problem


@pytest.fixture(scope="module")
def paper30():
    return paper_problem(N=30)


def test_a_small_sweep_keeps_the_cheapest_feasible_motion(paper30):
    # before: evaluations=12 returned a feasible 2.0331954 where a 24-point grid returned
    # 2.0262589: its finish made the least violating candidate (penalized 2.03311) feasible by hard
    # constraints, not the cheapest (penalized 2.02610, the same basin as the grid's)
    res = rr.search_initial_pose(paper30, "sweep", evaluations=12)
    assert res.feasible and res.best_origin == "hard"
    assert res.best.cost == pytest.approx(2.0262589, abs=1e-6)
    hard = [f for f in res.finished if f["feasible_by"] == "hard"]
    assert len(hard) == 1 and hard[0]["from_cost"] == pytest.approx(2.02627, abs=1e-5)
    grid = rr.search_initial_pose(paper30, "grid", grid_points=24)
    assert res.best.cost == pytest.approx(grid.best.cost, abs=1e-6)


def test_a_multistart_solve_stopped_off_the_task_start_is_projected_back_and_counted():
    # before: 1-iteration free-pose solves ended up to 0.0715 off the task's start; the finish
    # solved from one of them and the search raised PoseError ("theta0 puts the end effector
    # 0.00511 from the task start ... (tolerance 0.002)"), as on the Kinova work cell (0.05755)
    pb = paper_problem(N=20, pose_tolerance=2e-3)
    res = rr.search_initial_pose(pb, "multistart", starts=4, solver_options={"max_iter": 1})
    assert res.summary()["off_start"] == {"projected": 4, "dropped": 0}
    assert max(o.distance for o in res.off_start) == pytest.approx(0.0715, abs=1e-3)
    for e in res.evaluations:  # every pose on the task's start, its cost what its controls give
        assert np.linalg.norm(pb.task_error(e.theta0, pb.t0)) < 1e-9
        assert not e.converged
        assert e.cost == pytest.approx(pb.model.cost(e.theta0, e.v).value, rel=1e-12)
    assert not res.feasible and re.match(r"periodicity 0\.00378 rad .*> 0\.001", res.unmet), res.unmet


def test_a_pose_that_does_not_project_is_dropped_not_raised(monkeypatch):
    pb = paper_problem(N=20, pose_tolerance=2e-3)

    monkeypatch.setattr(runner, "MAX_POSE_SHIFT", 0.0)  # every projection moves a pose too far
    # every pose the 1-iteration solves ended at is dropped: nothing left, and the error says why
    with pytest.raises(
        rr.SearchError, match=r"evaluations: off start\); 4 solve\(s\) ended off the task's start"
    ):
        rr.search_initial_pose(pb, "multistart", starts=4, solver_options={"max_iter": 1}, finish=False)
    # with 10 iterations two solves converge on the start (kept), two stop off it (dropped)
    res = rr.search_initial_pose(pb, "multistart", starts=4, solver_options={"max_iter": 10}, finish=False)
    assert res.summary()["off_start"] == {"projected": 0, "dropped": 2}
    dropped = [e for e in res.evaluations if e.status == "off start"]
    assert len(dropped) == 2 and all(e.cost == float("inf") and e.v is None for e in dropped)
    assert "(> MAX_POSE_SHIFT)" in res.off_start[0].reason
    assert res.best.cost == pytest.approx(2.0263844, abs=1e-6)


def test_a_sweep_or_grid_too_sparse_to_trust_says_so_with_the_count_to_use(paper30):
    # the sweep at 2 evaluations happens to refine to the optimum, but half of it (1 per branch)
    # would have led to a basin 6.5 % dearer: nothing in its best would have said so
    with pytest.warns(
        rr.SparseSearchWarning,
        match=r"half its count \(2 → 1\) leads to Q\* = 2\.2784074, 6\.5 % dearer.*use evaluations=4 or more",
    ):
        res = rr.search_initial_pose(paper30, "sweep", evaluations=2, progress=False)
    assert res.resolution.resolved is False and res.summary()["resolved"] is False
    assert res.resolution.cost == pytest.approx(2.1393371, abs=1e-6)
    # the grid at 8 points per branch: its 4-point half finds only the far branch's basin (66 %)
    with pytest.warns(
        rr.SparseSearchWarning, match=r"\(8 → 4\) leads to Q\* = 3\.3873041, 66 % dearer.*grid_points=16"
    ):
        rr.search_initial_pose(paper30, "grid", grid_points=8, progress=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", rr.SparseSearchWarning)
        for method, count in (("sweep", 8), ("grid", 24)):  # both resolved, at the grid's optimum
            res = rr.search_initial_pose(paper30, method, progress=False, **{SIZE[method]: count})
            assert res.resolution.resolved and res.summary()["resolved"] is True
            assert res.best.cost == pytest.approx(2.0262589, abs=1e-6)


SIZE = {"sweep": "evaluations", "grid": "grid_points", "multistart": "starts"}


def _evaluation(alpha, branch, cost):
    return Evaluation(tuple(alpha), branch, (0.0,), cost, np.isfinite(cost), "solved", True)


class _Lattice:  # the two numbers of a manifold the lattice check reads
    def __init__(self, dim):
        self.dim = dim

    def alpha_range(self, branch):
        return (-np.pi, np.pi)


def test_the_lattice_check_finds_a_narrow_basin_that_half_the_grid_misses():
    # a 2-D landscape on an 8 x 8 grid: a wide shallow bowl (min 1.0 at index (2, 2)) and a narrow
    # deep one (0.5) at the odd index (5, 5): the 4 x 4 half sees only the wide one
    k = 8
    evals = []
    for i in range(k):
        for j in range(k):
            cost = 1.0 + 0.1 * ((i - 2) ** 2 + (j - 2) ** 2)
            cost = 0.5 if (i, j) == (5, 5) else cost
            alpha = -np.pi + 2 * np.pi * np.array([j, i]) / k  # meshgrid order: first α along j
            evals.append(_evaluation(alpha, 0, cost))
    res = half_lattice(evals, k, _Lattice(2))
    # its basin: (5, 5), its four neighbours and the three diagonals on the side away from the bowl
    assert not res.resolved and res.cost == 0.5 and res.half_cost == 1.0 and res.basin == 8
    evals[5 * k + 5] = _evaluation(evals[5 * k + 5].alpha, 0, 3.0)  # a bump, not a basin: resolved
    res = half_lattice(evals, k, _Lattice(2))
    assert res.resolved and res.cost == 1.0 and res.basin == k * k  # the bump descends to the bowl too
    # an unsolved point is no neighbour: on a 1-D cycle cut by two inf, the half's best (index 0,
    # cost 1.2) descends to 1.1 at index 1, not across the gap to the best 1.0 at index 3
    cyc = [1.2, 1.1, np.inf, 1.0, 1.3, np.inf, 1.25, 1.15]
    res = half_lattice(
        [_evaluation([-np.pi + 2 * np.pi * i / 8], 1, c) for i, c in enumerate(cyc)], 8, _Lattice(1)
    )
    assert not res.resolved and res.half_cost == 1.1 and res.basin == 2
    # the lattice is read from the spacing of the α, not from how many there are: without the
    # unsolved point at index 5 (a walk that stopped there) the cycle is still one of 8
    some = [_evaluation([-np.pi + 2 * np.pi * i / 8], 1, c) for i, c in enumerate(cyc) if i != 5]
    assert half_lattice(some, 8, _Lattice(1)) == res


def test_the_sequence_check_compares_the_first_half_of_a_search_with_all_of_it():
    costs = [3.0, 2.5, np.inf, 2.4, 2.0, 2.45]  # the best (2.0) only in the second half
    evals = [_evaluation([float(i)], 0, c) for i, c in enumerate(costs)]
    res = half_sequence(evals, 6, None)
    assert not res.resolved and res.half_cost == 2.5 and res.cost == 2.0 and res.basin == 1
    costs[1] = 2.009  # within 0.5 % of the best: the same answer
    res = half_sequence([_evaluation([float(i)], 0, c) for i, c in enumerate(costs)], 6, None)
    assert res.resolved and res.basin == 2
    assert half_sequence(evals[:1], 1, None) is None  # one evaluation: nothing to compare


def test_the_default_counts_reach_the_dense_optimum_and_are_resolved():
    # redres bench --only auto measures the Panda problems the same way: panda_pose_problem() sweep
    # 16 = sweep 64 (46.4436296), panda_problem() multistart 24 = multistart 96 (45.1190599)
    with warnings.catch_warnings():
        warnings.simplefilter("error", rr.SparseSearchWarning)
        paper = paper_problem(N=40)
        res = rr.search_initial_pose(paper, progress=False)
        dense = rr.search_initial_pose(paper, "grid", grid_points=72, progress=False)
        assert res.method == "sweep" and res.resolution.resolved
        assert res.best.feasible and res.best.cost == pytest.approx(dense.best.cost, rel=1e-7)
        planar = planar_problem(4, True, N=20)  # n − m = 2
        res = rr.search_initial_pose(planar, progress=False)
        dense = rr.search_initial_pose(planar, "multistart", starts=48, progress=False)
        assert res.method == "multistart" and res.resolution.resolved
        assert res.best.feasible and res.best.cost == pytest.approx(dense.best.cost, rel=1e-7)
