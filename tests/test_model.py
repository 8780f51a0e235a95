"""The model's Functions against independent hand formulas and finite differences."""

import ast
import re
import warnings

import numpy as np
import pytest
from conftest import fd_jacobian

import redres as rr
from redres.model.symbolic.null_space import basis_conditioning


def _f(fun, *args):
    return np.array(fun(*args), dtype=float)


def test_null_space_identities(paper_con):
    m = paper_con.model
    rng = np.random.default_rng(0)
    for _ in range(20):
        th = rng.uniform(-2, 2, 3)
        J, Jp, Z = _f(m.jacobian, th), _f(m.pinv, th), _f(m.Z, th)
        np.testing.assert_allclose(J @ (np.eye(3) - Jp @ J), 0, atol=1e-12)
        np.testing.assert_allclose(J @ Z.T, 0, atol=1e-12)
        np.testing.assert_allclose(Z @ Z.T, np.eye(1), atol=1e-12)
        np.testing.assert_allclose(Jp, np.linalg.pinv(J), atol=1e-10)


def test_null_space_basis_for_two_degrees_of_redundancy():
    arm = rr.PlanarArm([1.0, 0.9, 0.8, 0.7])
    task = rr.Circle((1.5, 0.5), 0.3)
    th = np.array([0.2, 0.5, -0.4, 0.6])
    x0 = arm.forward_kinematics(th)
    task = rr.Circle(x0 - [0.3, 0.0], 0.3)
    p = rr.Problem(arm, task, theta0=th, N=10)
    Z = _f(p.model.Z, th)
    assert Z.shape == (2, 4)
    np.testing.assert_allclose(Z @ Z.T, np.eye(2), atol=1e-12)
    np.testing.assert_allclose(arm.jacobian(th) @ Z.T, 0, atol=1e-10)  # P carries a 1e-12 guard


def _gram_schmidt_basis(J: np.ndarray, directions) -> np.ndarray:
    """Z by the book: the columns e_j of I projected by I − J⁺J, then modified Gram–Schmidt."""
    P = np.eye(J.shape[1]) - np.linalg.pinv(J) @ J
    rows: list[np.ndarray] = []
    for j in directions:
        v = P[:, j].copy()
        for q in rows:
            v -= (q @ v) * q
        rows.append(v / np.linalg.norm(v))
    return np.array(rows)


@pytest.mark.parametrize("make", [lambda: rr.examples.planar_problem(20), rr.examples.panda_problem])
def test_the_null_basis_is_gram_schmidt_of_the_projected_directions_and_its_motion_is_z_transpose_v(make):
    """The model forms Z through m×m matrices (O(m²(n − m)) for Zᵀv): at random poses it equals
    Gram–Schmidt on P E in numpy, and ``control`` equals Zᵀ((1 − s)v_k + s v_{k+1}); where the
    directions degenerate a Solution warns."""
    pb = make()
    model = pb.model
    rng = np.random.default_rng(1)
    for th in rng.uniform(-1.5, 1.5, (10, pb.n)):
        J = np.array(model.jacobian(th))
        if basis_conditioning(J[None], model.null_directions)[0] < 0.05:  # Z turns fast there
            continue
        Z = np.array(model.null_basis(th))
        np.testing.assert_allclose(Z, _gram_schmidt_basis(J, model.null_directions), atol=1e-9)
        np.testing.assert_allclose(Z @ Z.T, np.eye(pb.n - pb.m), atol=1e-10)
        v0, v1 = rng.normal(size=(2, pb.n - pb.m))
        u = np.array(model.control(th, v0, v1, 0.3)).ravel()
        np.testing.assert_allclose(u, Z.T @ (0.7 * v0 + 0.3 * v1), atol=1e-12)
    if pb.n - pb.m >= 10:  # far fewer operations than Gram–Schmidt's n(n − m)² (1 064 instead of 15 109)
        assert model.control.n_instructions() < pb.n * (pb.n - pb.m) ** 2 / 4


def test_a_solution_warns_where_its_null_directions_degenerate_and_others_can_be_chosen():
    """θ0 = (0, 1, 0, 0): joints 2 and 4 are collinear with the hand, so the directions of joints
    1 and 3 project onto dependent null-space vectors there (a default choice, found by a
    property test, on a task centred elsewhere)."""
    arm = rr.PlanarArm([1.0, 0.5, 1.0, 1.0])
    th0 = np.array([0.0, 1.0, 0.0, 0.0])
    task = rr.Circle(arm.forward_kinematics(th0) - [0.125, 0.0], 0.125)
    default = rr.Problem(arm, task, theta0=th0, N=12)
    assert "null_directions" not in default.describe()  # the default leaves fingerprints as they were
    pb = default.replace(null_directions=(0, 2))
    assert pb.model.null_directions == (0, 2) and pb.fingerprint() != default.fingerprint()
    with pytest.warns(rr.SingularityWarning, match=r"degenerate at t = 0 s.*\(0, 2\)") as seen:
        rr.solve_direct(pb)
    suggested = re.search(r"null_directions=(\(\d+, \d+\))", str(seen[0].message))
    assert suggested is not None  # a choice that stays well conditioned along the motion
    assert rr.solve_direct(pb.replace(null_directions=ast.literal_eval(suggested.group(1)))).converged
    other = pb.replace(null_directions=(1, 3))
    assert other.model.null_directions == (1, 3) and other.fingerprint() != pb.fingerprint()
    with warnings.catch_warnings():
        warnings.simplefilter("error", rr.SingularityWarning)
        assert rr.solve_direct(other).converged
    for bad in [(0,), (1, 1), (0, 4), (0.5, 1), "ab"]:
        with pytest.raises(rr.InvalidProblemError, match="null_directions"):
            pb.replace(null_directions=bad)
    with pytest.raises(rr.InvalidProblemError, match="n - m >= 2"):
        rr.examples.paper_problem(False).replace(null_directions=(0,))


def test_null_directions_maximize_the_worst_conditioning_over_the_manifold(monkeypatch):
    """Over its sampled poses, the choice beats every other choice (σ_min(P E) by SVD in numpy);
    with the exhaustive search switched off, the greedy choice is still well conditioned."""
    from itertools import combinations

    from redres.model.symbolic import null_space as kinematics
    from redres.model.tasks.kinematics import project_to_manifold

    pb = rr.examples.planar_problem(6)
    chosen = kinematics.null_directions(pb)
    rng = np.random.default_rng(0)  # the samples null_directions draws (its defaults)
    times = rng.uniform(pb.t0, pb.tf, 48)
    lo, hi = (
        np.maximum(b, -np.pi) if k == 0 else np.minimum(b, np.pi) for k, b in enumerate(pb.joint_limits)
    )
    poses = []
    for th, t in zip(rng.uniform(lo, hi, (48, 6)), times, strict=True):
        try:
            poses.append(project_to_manifold(pb.kinematics, th, t, tol=1e-8, max_iter=30))
        except rr.PoseError:
            continue
    Ps = [np.eye(6) - np.linalg.pinv(J) @ J for J in (np.array(pb.kinematics.jacobian(q)) for q in poses)]
    worst = {
        c: min(np.linalg.svd(P[:, c], compute_uv=False)[-1] for P in Ps) for c in combinations(range(6), 4)
    }
    assert worst[chosen] == pytest.approx(max(worst.values()), rel=1e-9)
    monkeypatch.setattr(kinematics, "MAX_DIRECTION_CHOICES", 0)
    greedy = kinematics.null_directions(pb)
    assert len(greedy) == 4 and worst[greedy] >= 0.5 * max(worst.values())


def _hand_costate_rate_and_dHdu(pb, th, u, psi, psie, t):
    """Eqs. (19) and (21) coded by hand, with the 2φᵢ that eq. 19 drops; derivatives of g, p and r
    by central finite differences, so nothing here comes from CasADi's autodiff."""
    m = pb.model
    n = pb.n
    g = lambda q: _f(m.g, q, u, t).ravel()
    p = lambda q: float(m.G(q, np.zeros(n), t)[1][1]) / pb.k_h  # the pose term of G*, divided by k_h
    r = lambda q: _f(m.r, q).ravel()
    W, A = pb.W, np.vstack([np.eye(n), -np.eye(n)])
    b = np.concatenate([pb.velocity_limits[1], -pb.velocity_limits[0]])
    gv = g(th)
    Hv = np.diag((A @ gv - b > 0).astype(float))
    Kt = np.diag(pb.K_t)
    dg = fd_jacobian(g, th)
    rv, dr = r(th), fd_jacobian(r, th)
    penalty = sum(2 * pb.phi[i] * rv[i] * dr[i] * (rv[i] > 0) for i in range(rv.size))
    psi_dot = (
        -dg.T @ (W @ gv + psi + A.T @ Kt.T @ Hv.T @ (A @ gv - b))
        - pb.k_h * fd_jacobian(p, th).ravel()
        - psie * penalty
    )
    J, Jp = _f(m.jacobian, th), _f(m.pinv, th)
    dHdu = (np.eye(n) - Jp @ J) @ ((W + A.T @ Kt.T @ Hv.T @ A) @ gv - A.T @ Kt.T @ Hv.T @ b + psi)
    return psi_dot, dHdu, rv, A @ gv - b


def test_autodiff_costates_equal_the_corrected_eqs_19_and_21(paper_con):
    pb = paper_con
    rng = np.random.default_rng(1)
    active_state = active_rate = 0
    for _ in range(30):
        # poses near and beyond the limits and the obstacle, controls that break the rate limits
        th = rng.uniform(-2.4, 2.4, 3)
        u, psi = rng.normal(0, 3, 3), rng.normal(0, 5, 3)
        psie, t = rng.uniform(0.5, 5), rng.uniform(0, 1)
        hand_rate, hand_dHdu, rv, ex = _hand_costate_rate_and_dHdu(pb, th, u, psi, psie, t)
        rate, rate_e = pb.model.costate_rate(th, 0.0, u, psi, psie, t)
        np.testing.assert_allclose(np.array(rate).ravel(), hand_rate, rtol=1e-6, atol=1e-5)
        assert float(rate_e) == 0.0  # eq. 20
        np.testing.assert_allclose(
            np.array(pb.model.dHdu(th, u, psi, psie, t)).ravel(), hand_dHdu, rtol=1e-9, atol=1e-9
        )
        active_state += bool(np.any(rv > 0))
        active_rate += bool(np.any(ex > 0))
    assert active_state >= 10 and active_rate >= 10  # the penalty branches were exercised


def test_eq_19_as_printed_misses_the_factor_two(paper_con):
    """The paper's eq. 19 (without 2φᵢ) differs from the true derivative where a constraint is active."""
    pb = paper_con
    th = np.array([1.9, 0.3, -0.2])  # joint 1 beyond its upper limit 1.7
    u, psi, psie = np.zeros(3), np.zeros(3), 1.0
    rate = np.array(pb.model.costate_rate(th, 0.0, u, psi, psie, 0.3)[0]).ravel()
    hand, *_ = _hand_costate_rate_and_dHdu(pb, th, u, psi, psie, 0.3)
    r1 = th[0] - 1.7
    printed = (
        hand
        + psie * 2 * pb.phi[0] * r1 * np.array([1.0, 0, 0])
        - psie * pb.phi[0] * r1 * np.array([1.0, 0, 0])
    )
    np.testing.assert_allclose(rate, hand, atol=1e-5)
    assert abs(printed[0] - rate[0]) == pytest.approx(pb.phi[0] * r1, rel=1e-6)


def test_running_cost_terms_are_eq_15(paper_con):
    pb = paper_con
    th, u, t = np.array([-1.5, 1.9, 1.3]), np.array([3.0, -4.0, 1.0]), 0.2
    G, terms = pb.model.G(th, u, t)
    g = np.array(pb.model.g(th, u, t)).ravel()
    J = pb.robot.jacobian(th)
    excess = np.concatenate([g - 2.0, -2.0 - g])
    expected = [
        0.5 * g @ g,
        1 / np.sqrt(np.linalg.det(J @ J.T)),
        0.5 * 100 * np.sum(np.maximum(excess, 0) ** 2),
    ]
    np.testing.assert_allclose(np.array(terms).ravel(), expected, rtol=1e-12)
    assert float(G) == pytest.approx(sum(expected), rel=1e-12)
    # the joint rate tracks the task: J g = ẋ
    np.testing.assert_allclose(J @ g, pb.task.velocity(t), atol=1e-12)


def test_terminal_cost_is_eqs_25_and_28(paper_con, paper_free):
    thf, th0 = np.array([0.1, 0.2, 0.3]), np.array([0.0, 0.1, 0.1])
    v = np.zeros(1)
    D, _terms = paper_con.model.D(thf, 0.05, th0, 0.0, v, v)
    assert float(D) == pytest.approx(0.5 * 1000 * np.sum((thf - th0) ** 2) + 0.5 * 1000 * 0.05**2)
    nat = paper_con.replace(boundary="natural")
    assert float(nat.model.D(thf, 0.05, th0, 0.0, v, v)[0]) == pytest.approx(0.5 * 1000 * 0.05**2)


def test_the_cycle_of_a_controller_closes_its_joint_rates_too(paper_con):
    """boundary="periodic": D also holds ½Δθ̇ᵀK_rΔθ̇, the joint-rate jump where the cycle restarts."""
    pb = paper_con.replace(boundary="periodic", rate_periodic_weights=7.0)
    thf, th0, vf, v0 = np.array([0.1, 0.2, 0.3]), np.array([0.0, 0.1, 0.1]), np.array([0.4]), np.array([-0.2])
    g = pb.model.joint_rate
    qdf = np.array(g(thf, pb.model.control(thf, vf, vf, 0.0), pb.tf)).ravel()
    qd0 = np.array(g(th0, pb.model.control(th0, v0, v0, 0.0), pb.t0)).ravel()
    D, terms = pb.model.D(thf, 0.05, th0, 0.0, vf, v0)
    rate = 0.5 * 7.0 * np.sum((qdf - qd0) ** 2)
    assert float(np.array(terms).ravel()[2]) == pytest.approx(rate, rel=1e-12) and rate > 0.1
    assert float(D) == pytest.approx(rate + 0.5 * 1000 * np.sum((thf - th0) ** 2) + 0.5 * 1000 * 0.05**2)
    # the paper's boundary closes the positions only
    assert float(np.array(paper_con.model.D(thf, 0.05, th0, 0.0, vf, v0)[1]).ravel()[2]) == 0.0


def test_discrete_adjoint_gradient_equals_finite_differences(paper):
    rng = np.random.default_rng(3)
    U = rng.normal(0, 1, (paper.N + 1, 1))
    Q, dQdU, _lam, dQdth0, *_ = paper.model.gradient(paper.theta0, U)
    f = lambda v: paper.model.cost(paper.theta0, v.reshape(U.shape))[0]
    idx = rng.choice(U.size, 12, replace=False)
    for i in idx:
        e = np.zeros(U.size)
        e[i] = 1e-5
        fd = (f(U.ravel() + e) - f(U.ravel() - e)) / 2e-5
        assert dQdU.ravel()[i] == pytest.approx(fd, rel=1e-6, abs=1e-6 * abs(Q) * 1e-3)
    # the gradient with respect to θ(t₀) (D depends on it too)
    g0 = fd_jacobian(lambda q: paper.model.cost(q, U)[0], paper.theta0, eps=1e-6).ravel()
    np.testing.assert_allclose(dQdth0, g0, rtol=1e-5)


@pytest.mark.slow
def test_null_basis_is_well_conditioned_over_the_pandas_whole_self_motion_manifold():
    """Z never depends on a start pose; over 300 random poses of Γ(x(t₀)) it stays orthonormal,
    in null(J), and the chosen joint directions keep σ_min(P E) >= 0.02 (measured 0.021, median
    0.68)."""
    from redres.model.tasks.kinematics import project_to_manifold

    p = rr.examples.panda_problem(N=10)
    dirs = p.model.null_directions
    rng = np.random.default_rng(1)
    sigmas = []
    for th in rng.uniform(*p.joint_limits, (300, 7)):
        try:
            q = project_to_manifold(p.kinematics, th, p.t0)
        except rr.PoseError:
            continue
        J = np.array(p.kinematics.jacobian(q))
        P = np.eye(7) - np.linalg.pinv(J) @ J
        sigmas.append(np.linalg.svd(P[:, list(dirs)], compute_uv=False)[-1])
        Z = _f(p.model.null_basis, q)
        np.testing.assert_allclose(Z @ Z.T, np.eye(4), atol=1e-12)
        np.testing.assert_allclose(J @ Z.T, 0, atol=1e-9)
    assert len(sigmas) > 250 and min(sigmas) > 0.02
