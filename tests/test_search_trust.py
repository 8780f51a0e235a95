"""A search's answer is the best it made, and a search says what it could not do.

The finish ranks its hard-constraint fallbacks by cost; a candidate the search made off the task
start is projected back or dropped, counted and reported (issue 30, items 3 and 10).
"""

import pytest

import redres as rr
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
