"""The direct method's NLP backends (issue 28): IPOPT and fatrop on one transcription.

fatrop takes the NLP stage by stage (the ``"stages"`` layout); on the paper's example it must
reach IPOPT's Q* (measured: to 1e-15 relative; asserted to 1e-9), and the layout must have the
structure fatrop relies on (no Hessian entry between stages: fatrop would drop it unseen).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import redres as rr
from redres.solvers.direct import backend_names, get_backend

pytestmark = pytest.mark.skipif(not ca.has_nlpsol("fatrop"), reason="this CasADi has no fatrop plugin")

#: How close fatrop's Q* must be to IPOPT's (relative): both stop at tol = 1e-6 on the same NLP.
SAME_COST = 1e-9


@pytest.mark.parametrize("constraints", [True, False], ids=["constrained", "free"])
def test_fatrop_reaches_ipopts_optimum_on_the_paper_example(constraints):
    pb = rr.examples.paper_problem(constraints)
    ipopt = rr.solve_direct(pb, compiled=False)
    fatrop = rr.solve_direct(pb, backend="fatrop")
    assert ipopt.converged and fatrop.converged, fatrop.message
    assert (fatrop.status, fatrop.solver_status) == ("converged", "Success")
    assert fatrop.extras["backend"] == "fatrop" and not fatrop.extras["kernels"]
    assert fatrop.cost == pytest.approx(ipopt.cost, rel=SAME_COST)
    if constraints:
        assert fatrop.cost == pytest.approx(2.2855713304, abs=1e-10)  # the pinned Q*
    np.testing.assert_allclose(fatrop.theta, ipopt.theta, atol=1e-6)
    assert fatrop.label == ipopt.label == "direct:penalty"


def test_fatrop_takes_a_free_pose_and_an_exact_closure():
    """A free initial pose: IPOPT's optimum (to 1e-9); the cycle closed exactly (IPOPT takes 75
    iterations to a neighbouring local optimum there, fatrop 8)."""
    pb = rr.examples.paper_problem(True)
    start = rr.solve_direct(pb, compiled=False)
    kw = dict(free_initial_pose=True, initial_guess=start)
    a, b = rr.solve_direct(pb, compiled=False, **kw), rr.solve_direct(pb, backend="fatrop", **kw)
    assert a.converged and b.converged, b.message
    assert b.cost == pytest.approx(a.cost, rel=SAME_COST)
    assert np.linalg.norm(pb.task_error(b.theta[0], pb.t0)) < 1e-6
    exact = rr.solve_direct(pb, backend="fatrop", closure="exact")
    assert exact.converged and exact.periodicity_error < 1e-6, exact.message


@pytest.mark.slow  # two hard-constraint solves, ~4 s
def test_fatrop_imposes_hard_limits_as_ipopt_does():
    pb = rr.examples.paper_problem(True, N=20)
    a = rr.solve_direct(pb, compiled=False, constraints="hard")
    b = rr.solve_direct(pb, backend="fatrop", constraints="hard")
    assert a.converged and b.converged, b.message
    assert b.cost == pytest.approx(a.cost, rel=1e-6) and b.max_violation < 1e-6


def test_the_stage_layout_has_the_structure_fatrop_needs():
    """Per stage its state then its control; the constraint Jacobian in the blocks fatrop's
    manual structure names (CasADi checks that when it builds the solver); the Lagrangian Hessian
    block-diagonal by stage."""
    pb = rr.examples.paper_problem(True, N=12)  # periodic positions: θ₀ is carried along
    nlp = rr.build_direct(pb, backend="fatrop")
    s = nlp.structure
    assert s is not None and len(s.nx) == len(s.nu) == len(s.ng) == pb.N + 1
    assert set(s.nx) == {3 + 1 + 1 + 3} and s.nu == (1,) * pb.N + (0,)  # θ, θ_{n+1}, v, carried θ₀
    assert sum(s.nx) + sum(s.nu) == nlp.nlp["x"].numel()
    hess = nlp.nlpsol.get_function("nlp_hess_l").sparsity_out(1)
    stage = np.repeat(np.arange(pb.N + 1), np.add(s.nx, s.nu))
    rows, cols = hess.get_triplet()
    assert np.array_equal(stage[rows], stage[cols])
    ipopt = rr.build_direct(pb)  # the same NLP in the blocks layout: fewer variables
    assert ipopt.structure is None and ipopt.nlp["x"].numel() < nlp.nlp["x"].numel()


def test_fatrop_reports_its_own_status_in_redres_words():
    pb = rr.examples.paper_problem(True, N=20)
    sol = rr.solve_direct(pb, backend="fatrop", max_iter=2)
    assert (sol.status, sol.solver_status) == ("max_iter", "MaxIterExceeded") and not sol.converged
    assert "fatrop did not converge" in sol.message


def test_an_unknown_backend_or_option_is_refused_naming_the_choices():
    pb = rr.examples.paper_problem(False, N=10)
    assert backend_names()[0] == "ipopt" and "fatrop" in backend_names()
    with pytest.raises(rr.InvalidOptionError, match="unknown backend 'knitro'; choose one of: ipopt, fatrop"):
        rr.solve_direct(pb, backend="knitro")
    with pytest.raises(rr.InvalidOptionError, match=r"fatrop refused solver_options\['acceptable_tol'\]"):
        rr.solve_direct(pb, backend="fatrop", solver_options={"acceptable_tol": 1e-4})
    with pytest.raises(rr.InvalidOptionError, match="ipopt_options are IPOPT's"):
        rr.solve_direct(pb, backend="fatrop", ipopt_options={"tol": 1e-8})
    with pytest.raises(rr.InvalidOptionError, match="unknown IPOPT option 'max_itr' in solver_options"):
        rr.solve_direct(pb, solver_options={"max_itr": 5})
    with pytest.raises(rr.InvalidOptionError, match="once"):
        rr.solve_direct(pb, solver_options={"tol": 1e-8}, ipopt_options={"tol": 1e-8})
    cubic = rr.Problem(pb.robot, pb.task, N=10, theta0=pb.theta0, hold="cubic")
    with pytest.raises(rr.InvalidOptionError, match="hold='linear' only"):
        rr.solve_direct(cubic, backend="fatrop")


def test_solver_options_reach_the_backend():
    pb = rr.examples.paper_problem(True, N=20)
    loose = rr.solve_direct(pb, backend="fatrop", solver_options={"tol": 1e-2})
    tight = rr.solve_direct(pb, backend="fatrop")
    assert loose.iterations < tight.iterations
    assert rr.build_direct(pb, backend="fatrop") is rr.build_direct(pb, backend="fatrop")  # one build
    assert get_backend("fatrop").layout == "stages" and get_backend("ipopt").layout == "blocks"


def test_a_search_runs_its_solves_on_the_backend_it_is_given():
    """``solver_options`` reach every stage-1 solve: fatrop's own option ``tol_acceptable``
    (IPOPT has none of that name) is taken, and the fingerprint tells the two searches apart."""
    from redres.drivers.stage2.search import search_fingerprint

    pb = rr.examples.paper_problem(False, N=20)
    kw = dict(method="grid", grid_points=2, progress=False, refine=False, finish=False, compiled=False)
    ipopt = rr.search_initial_pose(pb, **kw)
    own = {"backend": "fatrop", "solver_options": {"tol_acceptable": 1e-5}}
    fatrop = rr.search_initial_pose(pb, solver_options=own, **kw)
    assert not fatrop.failures and fatrop.best.cost == pytest.approx(ipopt.best.cost, rel=1e-6)
    with pytest.raises(rr.SearchError, match="unknown IPOPT option 'tol_acceptable'"):  # every solve
        rr.search_initial_pose(pb, solver_options={"solver_options": {"tol_acceptable": 1e-5}}, **kw)
    fp = lambda options: search_fingerprint(pb, "direct", ipopt.manifold, solver_options=options)
    assert fp(None) == fp({}) != fp({"backend": "fatrop"})
    with pytest.raises(rr.InvalidOptionError, match="no option"):
        rr.search_initial_pose(pb, solver_options={"bakend": "fatrop"}, **kw)
