"""Property tests over random planar arms, circles and initial poses."""

import numpy as np
import pytest
from conftest import fd_jacobian
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import redres as rr
from redres.model.symbolic.null_space import basis_conditioning

pytestmark = pytest.mark.slow  # stage-2 searches / whole pipelines: the full tier


@st.composite
def problems(draw):
    n = draw(st.integers(3, 5))
    lengths = draw(st.lists(st.floats(0.5, 2.0), min_size=n, max_size=n))
    theta0 = np.array(draw(st.lists(st.floats(-1.2, 1.2), min_size=n, max_size=n)))
    radius = draw(st.floats(0.1, 0.6))
    angle = draw(st.floats(-np.pi, np.pi))
    arm = rr.PlanarArm(lengths)
    x0 = arm.forward_kinematics(theta0)
    center = x0 - radius * np.array([np.cos(angle), np.sin(angle)])
    try:
        return rr.Problem(
            arm,
            rr.Circle(center, radius, start_angle=angle),
            theta0=theta0,
            N=12,
            joint_limits=(-2.0 * np.ones(n), 2.0 * np.ones(n)),
            velocity_limits=(-4.0 * np.ones(n), 4.0 * np.ones(n)),
        )
    except rr.InvalidProblemError:
        assume(False)


SETTINGS = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(pb=problems(), seed=st.integers(0, 1000))
def test_adjoint_gradient_matches_finite_differences(pb, seed):
    m = pb.model
    assume(float(np.min([m.manipulability(th) for th in [pb.theta0]])) > 1e-3)
    U = np.random.default_rng(seed).normal(0, 0.5, (pb.N + 1, pb.n - pb.m))
    Q, dQdU, *_ = m.gradient(pb.theta0, U)
    assume(np.isfinite(Q))
    if m.null_directions is not None:  # where the null-space coordinates degenerate (σ → 0: e.g.
        # θ0 = (0, 1, 0, 0), joints 2 and 4 collinear with the hand; the Solution warns there),
        # the basis' rounding (≈ 1e-16/σ², 3e-11 in Q* at σ = 0.011) swamps the differences
        th = m.rollout(pb.theta0, U).theta
        Js = np.array([np.array(m.jacobian(q)) for q in th])
        assume(basis_conditioning(Js, m.null_directions).min() > 0.05)
    fd = fd_jacobian(lambda v: m.cost(pb.theta0, v.reshape(U.shape))[0], U.ravel(), eps=1e-6).reshape(U.shape)
    np.testing.assert_allclose(dQdU, fd, rtol=1e-4, atol=1e-6 * max(1.0, abs(Q)))


@SETTINGS
@given(pb=problems())
def test_solvers_never_claim_success_with_nan_or_violations(pb, tmp_path_factory):
    try:
        sols = [
            rr.solve_indirect(pb, "lbfgs", max_iter=300),
            rr.solve_direct(pb),
            rr.solve_direct(pb, constraints="hard"),
        ]
    except rr.SingularityError:
        return  # reported, not silent
    for s in sols:
        if s.success:  # converged and feasible
            assert np.isfinite(s.cost) and np.all(np.isfinite(s.theta)) and np.all(np.isfinite(s.u))
    hard = sols[-1]
    if hard.success:
        assert max(hard.violations().values()) <= 1e-6
    # save/load round-trips bit-exactly
    path = tmp_path_factory.mktemp("p") / "s.npz"
    back = rr.Solution.load(sols[1].save(path), pb)
    for k in ("t", "theta", "theta_e", "u"):
        assert np.array_equal(getattr(back, k), getattr(sols[1], k))
    assert back.cost == sols[1].cost and back.cost_terms == sols[1].cost_terms
