"""Q*(N) converges fast with the first-order hold of the controls (issue 13)."""

import numpy as np
import pytest

import redres as rr
from redres.drivers.convergence import convergence_study, richardson

#: The N -> infinity limit of the constrained paper example, from N = 200/400/800 (measured:
#: 2.2855094, 2.2854999, 2.2854995; Richardson order 4.6).
PAPER_LIMIT = 2.2854995


def test_richardson_recovers_a_known_limit_and_order():
    N = np.array([100, 200, 400])
    limit, p = richardson(N, 3.0 + 0.7 * N**-2.5)
    assert limit == pytest.approx(3.0, abs=1e-12) and p == pytest.approx(2.5, rel=1e-9)
    assert np.isnan(richardson([100, 200, 400], [1.0, 1.0, 1.0])[1])  # at rounding level
    with pytest.raises(rr.InvalidOptionError, match="one ratio"):
        richardson([100, 200, 300], [1.0, 0.5, 0.4])


@pytest.mark.slow
def test_constrained_paper_example_converges_with_order_above_two(paper_con):
    study = convergence_study(paper_con, Ns=(50, 100, 200))
    assert study.cost == pytest.approx((2.2859290, 2.2855713, 2.2855094), abs=2e-7)
    assert study.order > 2.0  # measured 2.53 (the held-at-the-node controls had 1.6)
    assert study.limit == pytest.approx(PAPER_LIMIT, rel=2e-6)
    # the default N = 100 is within 5e-5 of the limit; N = 50 is not within 1e-4
    assert abs(study.cost[1] - PAPER_LIMIT) / PAPER_LIMIT < 5e-5
    assert study.first_within(1e-4)[0] == 100
    assert all(study.converged) and max(study.iterations) <= 20
    assert "limit" in study.table()


def test_bad_grids_are_refused(paper_free):
    with pytest.raises(rr.InvalidOptionError, match="three increasing"):
        convergence_study(paper_free, Ns=(100, 50, 200))
