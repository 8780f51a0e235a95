"""The IPOPT multiple-shooting cross-check on the paper's example."""

import numpy as np
import pytest

import redres as rr

# Measured with redres 0.1.0 (IPOPT tol 1e-6, N = 100, RK4 1 substep); pinned to 4 digits.
PAPER_COST = {"free": 2.164701, "constrained": 2.285571}


def _variant(p):
    return "constrained" if p.has_state_penalty else "free"


def test_solve_direct_succeeds_with_the_pinned_cost(paper, direct):
    assert direct.converged, direct.message
    assert (direct.status, direct.solver_status) == ("converged", "Solve_Succeeded")
    assert direct.cost == pytest.approx(PAPER_COST[_variant(paper)], abs=5e-6)
    assert direct.periodicity_error < 1e-2
    assert direct.tracking_error < 1e-6
    assert direct.cost == pytest.approx(sum(direct.cost_terms.values()), rel=1e-12)
    assert direct.extras["objective"] == pytest.approx(direct.cost, rel=1e-6)  # same Q* as the NLP's
    assert direct.theta.shape == (101, 3) and direct.u.shape == (101, 3) and direct.t.shape == (101,)
    assert direct.v.shape == (101, 1)
    # the controls live in the null space of J at their nodes
    J = np.stack([paper.robot.jacobian(th) for th in direct.theta])
    assert np.abs(np.einsum("kmn,kn->km", J, direct.u)).max() < 1e-8


def test_penalties_pay_off_on_the_constrained_example(direct_free, direct_con):
    """Fig. 1 vs Fig. 2: without penalties the motion runs into the obstacle and past the rate limits."""
    v_free, v_con = direct_free.violations(), direct_con.violations()
    assert v_free["r7"] > 0.15 and v_free["velocity_limits"] > 0.5  # r7: depth 0.168 (R² − d² > 0.4)
    assert v_con["r7"] < 0.03 and v_con["velocity_limits"] < 0.12 and v_con["joint_limits"] < 0.01
    assert direct_con.cost_terms["state_penalty"] > 0


@pytest.fixture(scope="module")
def hard(paper_con):
    return rr.solve_direct(paper_con, constraints="hard")


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
def test_hard_constraints_hold_on_the_fine_grid(hard):
    assert hard.converged, hard.message
    # every limit is held, but from the paper's θ(0) the cycle cannot close with the rate limits
    assert [c.name for c in hard.verdict.failed] == ["periodicity"]
    assert max(hard.violations().values()) <= 1e-6
    assert hard.tracking_error < 1e-6


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine (with its fixture)
def test_hard_costs_at_least_the_penalty_optimum(hard, direct_con):
    assert hard.cost >= direct_con.cost
    # what the penalty buys: with the rate limits held exactly the motion cannot close its cycle
    # from the paper's θ(0); the periodic term of D takes the gap
    assert hard.periodicity_error > 10 * direct_con.periodicity_error


def test_halving_the_integration_step_changes_the_optimal_cost_by_less_than_1e4(paper, direct):
    finer = rr.solve_direct(paper.replace(substeps=2 * paper.substeps))
    assert finer.converged
    assert abs(finer.cost - direct.cost) / direct.cost < 1e-4


def test_free_initial_pose_stays_on_the_manifold_and_lowers_the_cost(paper, direct):
    free = rr.solve_direct(paper, free_initial_pose=True, initial_guess=direct)
    assert free.converged
    x0 = paper.task.position(paper.t0)
    assert np.linalg.norm(paper.robot.forward_kinematics(free.theta[0]) - x0) < 1e-6
    assert free.cost < direct.cost


def test_warm_start_from_the_solution_takes_few_iterations(paper, direct):
    again = rr.solve_direct(paper, initial_guess=direct)
    assert again.converged and again.iterations <= 3
    assert again.cost == pytest.approx(direct.cost, rel=1e-8)


def test_non_convergence_is_reported_not_raised(paper_con):
    sol = rr.solve_direct(paper_con, ipopt_options={"max_iter": 2})
    assert not sol.converged
    assert (sol.status, sol.solver_status) == ("max_iter", "Maximum_Iterations_Exceeded")
    assert "did not converge" in sol.message


def test_build_direct_exposes_the_nlp(paper_con):
    nlp = rr.build_direct(paper_con, constraints="hard", closure="exact")
    names = [g for g, _ in nlp.constraint_groups]
    assert names == [
        "shooting theta",
        "shooting penalty_state",
        "state constraints",
        "velocity limits",
        "periodicity",
    ]
    assert nlp.nlp["x"].numel() == 101 * 3 + 101 + 101 * 1  # θ, θ_{n+1}, v at every node
    assert rr.build_direct(paper_con, constraints="hard", closure="exact") is nlp  # cached per model


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        (dict(constraints="soft"), "unknown constraints 'soft'; choose one of: penalty, hard"),
        (dict(closure="maybe"), "unknown closure"),
        (dict(initial_guess="x"), "initial_guess must be a Solution"),
    ],
)
def test_bad_options(paper_free, kw, message):
    with pytest.raises(rr.InvalidOptionError, match=message):
        rr.solve_direct(paper_free, **kw)


def test_exact_periodicity_needs_a_periodic_problem():
    p = rr.examples.paper_problem(False, boundary="natural")
    with pytest.raises(rr.InvalidOptionError, match="closure='exact' needs"):
        rr.solve_direct(p, closure="exact")


def test_guess_on_another_grid_is_refused(paper_free, direct_free):
    with pytest.raises(rr.InvalidOptionError, match="shape"):
        rr.solve_direct(paper_free.replace(N=50), initial_guess=direct_free)
