"""The hand-written expert peer (redres.reports.expert): own kinematics, solves against redres's."""

from __future__ import annotations

import numpy as np
import pytest

from redres import examples, solve_direct
from redres.reports.expert import PandaKinematics, build_expert, expert_solve
from redres.reports.expert import nlp as expert_nlp

#: Q*(N → ∞) of panda_problem() by redres (Richardson of N = 200, 400, 800 at IPOPT tol 1e-10);
#: the peer's limit agrees to ~1e-8 relative (EXPERT_NOTES.md).
PANDA_LIMIT = 45.1749971


@pytest.fixture(scope="module")
def panda():
    return examples.panda_problem()


def test_own_kinematics_match_redres_panda(panda):
    """FK, joint origins, orientation and the geometric Jacobian equal examples.panda()'s to 1e-12."""
    kin, robot = PandaKinematics(), panda.robot
    rng = np.random.default_rng(7)
    lo, hi = robot.joint_limits
    for q in rng.uniform(lo, hi, (20, 7)):
        assert np.abs(np.array(kin.fk(q)).ravel() - robot.forward_kinematics(q)).max() < 1e-12
        assert np.abs(np.array(kin.rotation(q)) - robot.rotation(q)).max() < 1e-12
        J = np.array(kin.jacobian(q))
        assert np.abs(J - robot.geometric_jacobian(q, orientation=True)).max() < 1e-12
        points = kin.points(q)
        for i in range(7):
            assert np.abs(np.array(points[i]).ravel() - robot.point(f"joint{i + 1}", q)).max() < 1e-12
    # the Jacobian is the derivative of the FK (independent of redres): central differences
    q, dq = rng.uniform(lo, hi), 1e-6
    fd = np.column_stack(
        [(np.array(kin.fk(q + dq * e)) - np.array(kin.fk(q - dq * e))).ravel() / (2 * dq) for e in np.eye(7)]
    )
    assert np.abs(fd - np.array(kin.jacobian(q))[:3]).max() < 1e-8


def test_interval_step_is_sx_and_the_nlp_mx(panda):
    nlp = build_expert(panda, 8)
    assert nlp.spec.step.is_a("SXFunction")
    assert nlp.spec.step.n_instructions() > 0
    assert not nlp.compiled and nlp.library is None


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
def test_interpreted_solve_near_redres(panda):
    """Tracking formulation, N = 10: converged, on the task, Q* near redres's.

    Measured at N = 10: peer 45.186885, redres 45.186731, both 2.6e-4 relative above the N → ∞
    limit 45.1749971; at this N the two discretizations may differ by up to their distance from the
    limit, so the test allows 1e-3 relative (4× that) between them and 1e-3 from the limit.
    """
    res = expert_solve(panda, 10)
    assert res["status"] == "Solve_Succeeded"
    assert np.isfinite(res["cost"])
    assert abs(res["cost"] - res["objective"]) < 1e-8 * res["cost"]
    assert res["task_error"] < 1e-3  # RK4 drift of the tracking rate, O(h⁴): 1.3e-4 m at N = 10
    ref = solve_direct(panda.replace(N=10), compiled=False)
    assert abs(res["cost"] - ref.cost) < 1e-3 * ref.cost
    assert abs(res["cost"] - PANDA_LIMIT) < 1e-3 * PANDA_LIMIT
    # the node controls are the joint rates: J(θ_k)u_k = ẋ_d(t_k)
    spec = build_expert(panda, 10).spec
    dv = np.array(spec.velocity_error.map(10)(res["theta"][:-1].T, res["u"].T, spec.t[None, :-1]))
    assert np.abs(dv).max() < 1e-6


def test_chord_formulation_converges_from_below(panda):
    """θ̇ = u_k with the task at the nodes: on the task there, Q* below the limit (the chords cut
    the corners; measured 0.14 % low at N = 20, order 2)."""
    res = expert_solve(panda, 20, formulation="chord")
    assert res["status"] == "Solve_Succeeded"
    assert res["task_error"] < 1e-6
    assert 0 < PANDA_LIMIT - res["cost"] < 3e-3 * PANDA_LIMIT


@pytest.mark.slow
def test_compiled_equals_interpreted(panda, tmp_path):
    """The compiled NLP (C of the whole NLP, gcc -O1: ~30 s) gives the interpreted iterates."""
    a = expert_solve(panda, 6)
    b = expert_solve(panda, 6, compiled=True, cache_dir=tmp_path)
    assert b["compile_time"] > 0 and b["iterations"] == a["iterations"]
    assert abs(a["cost"] - b["cost"]) < 1e-9 * a["cost"]
    expert_nlp._BUILT.clear()  # as a fresh process: load the cached library
    c = expert_solve(panda, 6, compiled=True, cache_dir=tmp_path)
    assert c["compile_time"] == 0 and c["compile_time_once"] == b["compile_time"]
    assert c["cost"] == b["cost"]
