"""A loaded Solution's ``converged`` and ``status`` are earned at load, never read from the file.

:func:`redres.results.solution_file.establish`: a first-order check at the loaded controls (T_c of
the model's exact gradient of Q*), per formulation; the file's flags are kept only as claims.
"""

import json

import numpy as np
import pytest

import redres as rr
from redres.examples import paper_problem
from redres.results.solution_file import STATIONARITY_TOLERANCE


@pytest.fixture(scope="module")
def small():
    return paper_problem(N=20)


def _edited(path, out, **changes):
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["meta"] = np.array(json.dumps(json.loads(str(arrays["meta"])) | changes))
    np.savez(out, **arrays)
    return out


def test_a_short_solve_edited_to_say_converged_loads_not_converged(small, tmp_path):
    # before: a 3-iteration IPOPT solve (status max_iter) edited to say converged loaded as
    # converged; its gradient at the loaded controls gives T_c = 8.35e3 (the optimum's: 5e-17)
    short = rr.solve_direct(small, max_iter=3)
    assert short.status == "max_iter" and short.cost == pytest.approx(3.3141618, rel=1e-6)
    lie = _edited(
        short.save(tmp_path / "short.npz"),
        tmp_path / "lie.npz",
        converged=True,
        success=True,
        status="converged",
        solver_status="Solve_Succeeded",
        message="converged",
    )
    back = rr.Solution.load(lie, small)
    assert (back.converged, back.status, back.success, back.solver_status) == (
        False,
        "not_stationary",
        False,
        "",
    )
    assert back.extras["loaded_check"]["T_c"] == pytest.approx(8353.15, rel=1e-3)
    assert "T_c = 8.35e+03 > STATIONARITY_TOLERANCE = 0.0001" in back.message
    assert back.extras["file_claims"]["converged"] is True  # kept, as a claim only
    assert "not_stationary" in rr.STATUSES
    assert rr.Solution.load(lie).status == "unverified"  # without a problem nothing is checked


def test_an_optimum_loads_converged_by_its_own_gradient(small, tmp_path):
    sol = rr.solve_direct(small)
    back = rr.Solution.load(sol.save(tmp_path / "opt.npz"), small)
    assert back.converged and back.status == "converged" and back.success == sol.success
    assert back.extras["loaded_check"]["T_c"] < 1e-12  # 4.8e-17 measured
    # a file that says it failed is judged by its motion too: the same optimum loads converged
    told = rr.Solution.load(_edited(tmp_path / "opt.npz", tmp_path / "modest.npz", converged=False), small)
    assert told.converged and told.status == "converged"


def test_a_free_pose_solve_is_checked_along_the_manifold_too(small, tmp_path):
    free = rr.solve_direct(small, free_initial_pose=True)
    back = rr.Solution.load(free.save(tmp_path / "free.npz"), small)
    assert back.converged and back.extras["loaded_check"]["pose"] < 1e-12  # 5e-19 measured
    # its controls from another pose on Γ: still stationary in v, not along Γ
    fixed = rr.solve_direct(small)
    path = fixed.save(tmp_path / "fixed.npz")
    claims_free = _edited(path, tmp_path / "cf.npz", formulation="penalty:free-pose")
    moved = rr.Solution.load(claims_free, small)
    assert moved.status == "not_stationary" and moved.extras["loaded_check"]["pose"] > STATIONARITY_TOLERANCE


def test_a_hard_optimum_loads_unverified_with_how_to_re_establish_it(small, tmp_path):
    hard = rr.solve_direct(small, constraints="hard")
    assert hard.converged
    back = rr.Solution.load(hard.save(tmp_path / "hard.npz"), small)
    # active constraints: Q*'s gradient alone is not zero there, and the multipliers are not checked
    assert (back.converged, back.status, back.success) == (False, "unverified", False)
    assert back.extras["loaded_check"]["T_c"] > STATIONARITY_TOLERANCE
    assert "initial_guess=sol" in back.message and "constraints='hard'" in back.message
    assert back.verdict.feasible == hard.verdict.feasible  # the verdict is recomputed
