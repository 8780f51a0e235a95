"""Stage 1: the paper's steepest descent and its faster variants, against the direct optimum."""

import numpy as np
import pytest

import redres as rr
from redres.solvers.indirect import default_gain


def _smooth_controls(problem, scale=3.0):
    return scale * np.sin(2 * np.pi * problem.t)[:, None]


def test_continuous_costate_gradient_approaches_the_discrete_one(paper):
    """∂𝓗/∂v(t_k) from the backward-integrated eq. (19) → (∂Q*/∂v_k)/(h w_k) as h → 0."""
    errors = []
    for N in (100, 200):
        pb = paper.replace(N=N)
        V = _smooth_controls(pb)
        theta, theta_e, _ = pb.model.rollout(pb.theta0, V)
        psi, psi_e, dHdv, _ = pb.model.costates(theta, theta_e, V)
        _, dQdV, lam, *_ = pb.model.gradient(pb.theta0, V)
        discrete = dQdV / (pb.h * pb.model.node_weights[:, None])
        errors.append(np.abs(dHdv - discrete).max() / np.abs(discrete).max())
        assert np.abs(psi - lam).max() / np.abs(lam).max() < 5e-3  # ψ(t_k) ≈ λ_k
        assert psi_e == pytest.approx(pb.k_f * theta_e[-1])  # eq. 29 with the penalty's D
    assert errors[1] < 0.6 * errors[0]
    assert errors[1] < 0.02


@pytest.fixture(scope="module")
def lbfgs_free(paper_free):
    return rr.solve_indirect(paper_free, "lbfgs")


@pytest.fixture(scope="module")
def lbfgs_con(paper_con):
    return rr.solve_indirect(paper_con, "lbfgs")


@pytest.mark.parametrize("variant", ["free", "con"])
def test_lbfgs_reaches_the_direct_optimum(variant, request):
    sol = request.getfixturevalue(f"lbfgs_{variant}")
    ref = request.getfixturevalue(f"direct_{variant}")
    assert sol.converged, sol.message
    assert abs(sol.cost - ref.cost) / ref.cost < 1e-3
    assert np.abs(sol.theta - ref.theta).max() < 1e-2
    cmp = rr.compare(sol, ref)
    assert cmp.max_theta_difference < 1e-2 and abs(cmp.relative_cost_difference) < 1e-3
    assert "Q*" in str(cmp) and "violation: r7" in str(cmp)
    # the history is the run: the costs decrease, the first entry is u = 0
    h = sol.history
    assert len(h["cost"]) == sol.iterations + 1 and np.all(np.diff(h["cost"]) <= 0)
    assert sol.psi.shape == (101, 3)


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
def test_paper_method_descends_monotonically_to_the_direct_optimum(paper_free, direct_free):
    sol = rr.solve_indirect(paper_free, "paper")
    h = sol.history["cost"]
    assert np.all(np.diff(h) <= 1e-12)
    assert sol.cost <= 1.01 * direct_free.cost
    assert sol.converged and sol.history["T_c"][-1] <= 1e-4
    assert sol.extras["gain"] == pytest.approx(default_gain(paper_free)) == pytest.approx(1 / 1001)
    first_within_1pct = int(np.argmax(h <= 1.01 * direct_free.cost))
    print(f"paper method: within 1% after {first_within_1pct} iterations, converged after {sol.iterations}")
    # the costates obey the boundary condition ψ(t_f) = K_f (θ(t_f) − θ(t₀)) (eq. 26 with D)
    np.testing.assert_allclose(sol.psi[-1], 1000 * (sol.theta[-1] - sol.theta[0]), rtol=1e-9)


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
def test_armijo_descends_whatever_the_gain(paper_free, direct_free):
    sol = rr.solve_indirect(paper_free, "armijo", gain=1.0, max_iter=400)
    h = sol.history["cost"]
    assert np.all(np.diff(h) < 0)
    assert sol.cost <= 1.01 * direct_free.cost


def test_a_too_large_gain_backs_off_without_nan(paper_con):
    """The plain eq. (32) diverged with gain 1e-3 at iteration 1; the safeguard halves it instead."""
    sol = rr.solve_indirect(paper_con, "paper", gain=1e-3, max_iter=50)
    h = sol.history["cost"]
    assert np.all(np.diff(h) <= 0) and sol.extras["rejected_steps"] > 0
    assert np.isfinite(sol.cost) and np.all(np.isfinite(sol.theta)) and h[-1] < 0.01 * h[0]


def test_max_iter_reached_is_not_success(paper_free):
    sol = rr.solve_indirect(paper_free, "paper", max_iter=5)
    assert not sol.converged and sol.status == "max_iter" and sol.iterations == 5


def test_paper_method_with_a_smaller_gain_handles_the_constraints(paper_con, direct_con):
    sol = rr.solve_indirect(paper_con, "paper", gain=1e-5, max_iter=300)
    h = sol.history["cost"]
    assert np.all(np.diff(h) <= 1e-12)
    assert h[-1] < 0.01 * h[0]  # from 1553 (the pseudoinverse motion) to a few units
    assert sol.cost < 1.15 * direct_con.cost  # measured 2.59 after 300 iterations, 2.314 after 5000


def test_natural_boundary_conditions_free_the_final_pose(paper_free):
    nat = paper_free.replace(boundary="natural")
    sol = rr.solve_indirect(nat, "lbfgs")
    assert sol.converged
    np.testing.assert_array_equal(sol.psi[-1], 0.0)  # Table 1: ψ(t_f) = 0
    assert sol.cost_terms["periodic"] == 0.0
    assert sol.cost < rr.solve_direct(paper_free).cost  # fewer requirements, lower cost


def test_initial_pose_gradient_vanishes_at_the_free_pose_optimum(paper, direct):
    g = rr.initial_pose_gradient(direct)
    assert g.shape == (1,) and abs(g[0]) > 1e-2  # the paper's θ(0) is not the best start
    free = rr.solve_direct(paper, free_initial_pose=True, initial_guess=direct)
    assert abs(rr.initial_pose_gradient(free)[0]) < 1e-4 * abs(g[0]) + 1e-5


def test_initial_pose_gradient_predicts_the_cost_change_along_the_manifold(paper_free, lbfgs_free):
    """dQ*/ds along Z(θ₀) equals the finite difference of Q* of re-solved problems (envelope theorem)."""
    g = rr.initial_pose_gradient(lbfgs_free)[0]
    z = np.array(paper_free.model.Z(paper_free.theta0)).ravel()
    costs = []
    for s in (-1e-3, 1e-3):
        pb = paper_free.replace(theta0=paper_free.theta0 + s * z)  # projected back onto Γ
        costs.append(rr.solve_indirect(pb, "lbfgs", initial_guess=lbfgs_free).cost)
    assert (costs[1] - costs[0]) / 2e-3 == pytest.approx(g, rel=2e-2)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        (dict(variant="newton"), "unknown variant 'newton'; choose one of: paper, armijo, lbfgs"),
        (dict(gain=-1.0), "gain must be > 0"),
        (dict(gain=[1.0, 2.0]), r"shape \(1,\)"),
        (dict(costates="adjoint"), "unknown costates 'adjoint'; choose one of: discrete, continuous"),
        (dict(epsilon=np.nan), "epsilon must be finite"),
        (dict(max_iter=-1), "max_iter"),
        (dict(initial_guess=3), "initial_guess"),
    ],
)
def test_bad_options(paper_free, kw, message):
    with pytest.raises(rr.InvalidOptionError, match=message):
        rr.solve_indirect(paper_free, **kw)
