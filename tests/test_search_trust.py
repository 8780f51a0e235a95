"""A search's answer is the best it made, and a search says what it could not do.

The finish ranks its hard-constraint fallbacks by cost; a candidate the search made off the task
start is projected back or dropped, counted and reported (issue 30, items 3 and 10).
"""

import re

import numpy as np
import pytest

import redres as rr
from redres.drivers.stage2 import runner
from redres.examples import paper_problem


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
