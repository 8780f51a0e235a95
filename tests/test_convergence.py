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
    assert np.isnan(richardson([100, 200, 400], [1.0, 1.0, 1.0])).all()  # at rounding level: no limit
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


def test_a_study_that_is_not_asymptotic_has_no_limit(paper_free):
    # before: limit = Q*(8) with order nan, and first_within(1e-6) answered N = 8
    study = convergence_study(paper_free, Ns=(2, 4, 8))
    assert np.isnan(study.limit) and np.isnan(study.order) and np.isnan(study.relative_error).all()
    assert "do not shrink monotonically" in study.reason
    with pytest.raises(rr.ConvergenceError, match="no limit to compare with: Q\\* on N = 2, 4, 8 changes"):
        study.first_within(1e-6)
    assert "limit unknown" in study.table() and "converged" in study.table()


def test_unconverged_solves_give_no_limit(paper_free):
    # before: a solver capped at 2 iterations gave a limit of 73.5 "within 1e-2"
    study = convergence_study(paper_free, Ns=(25, 50, 100), solve=lambda p: rr.solve_direct(p, max_iter=2))
    assert study.converged == (False, False, False) and study.status == ("max_iter",) * 3
    assert (
        np.isnan(study.limit) and "N = 25 (max_iter), N = 50 (max_iter), N = 100 (max_iter)" in study.reason
    )
    assert study.table().splitlines()[1].endswith("max_iter")
    with pytest.raises(rr.ConvergenceError, match="did not converge"):
        study.first_within(1e-2)


def test_only_a_converged_grid_answers_first_within():
    study = rr.ConvergenceStudy((1, 2, 4, 8), (1.05, 1.5, 1.25, 1.125), (1,) * 4, (0.1,) * 4,
                                (False, True, True, True), 1.0, 1.0)  # fmt: skip
    assert study.first_within(0.6) == (2, 0.1)  # before: N = 1, within 0.05 but not converged


def test_a_solve_that_is_not_a_solver_is_refused(paper_free):
    # before: lambda p: 1.0 raised AttributeError: 'float' object has no attribute 'cost'
    with pytest.raises(rr.InvalidOptionError, match=r"must return a redres Solution; .* returned float 1\.0"):
        convergence_study(paper_free, Ns=(2, 4, 8), solve=lambda p: 1.0)
    calls = []
    with pytest.raises(rr.InvalidOptionError, match=r"callable as solve\(problem\)"):
        convergence_study(paper_free, Ns=(2, 4, 8), solve=lambda: calls.append(1))
    with pytest.raises(rr.InvalidOptionError, match="a registered solver's name or a callable"):
        convergence_study(paper_free, Ns=(2, 4, 8), solve=1.0)
    with pytest.raises(rr.InvalidOptionError, match="unknown solver 'ipopt'"):
        convergence_study(paper_free, Ns=(2, 4, 8), solve="ipopt")
    with pytest.raises(rr.InvalidOptionError, match="one ratio"):
        convergence_study(paper_free, Ns=(2, 4, 7), solve=lambda p: calls.append(1))
    assert not calls  # refused before any solve
