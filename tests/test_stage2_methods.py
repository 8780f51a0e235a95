"""Stage-2 methods are one module each (issue 28): found by their module, sized by their own count,
fingerprinted by what they plan, refined as they say."""

from __future__ import annotations

import numpy as np
import pytest

import redres as rr
from redres.drivers.stage2 import SearchOptions
from redres.drivers.stage2.methods import Method, count_names, get_method, method_names, register_method
from redres.drivers.stage2.methods.lhs import latin_hypercube
from redres.drivers.stage2.search import search_fingerprint

QUICK = dict(progress=False, finish=False, compiled=False)


def test_every_module_of_the_package_is_a_method():
    assert method_names() == ("grid", "ep", "cma", "sweep", "multistart", "lhs")
    assert count_names() == ("grid_points", "evaluations", "starts")
    assert get_method("sweep").refinement is not get_method("grid").refinement  # its own: the minima
    assert get_method("multistart").refinement is None  # its solves optimize the pose already


def test_a_latin_hypercube_has_one_point_in_every_stratum():
    pts = latin_hypercube(7, 3, -np.pi, np.pi, np.random.default_rng(0))
    assert pts.shape == (7, 3) and np.all((pts >= -np.pi) & (pts < np.pi))
    strata = np.floor((pts + np.pi) / (2 * np.pi) * 7).astype(int)
    assert all(sorted(strata[:, j]) == list(range(7)) for j in range(3))


def test_lhs_searches_every_branch_with_its_count(paper_free):
    pb = paper_free.replace(N=20)
    res = rr.search_initial_pose(pb, "lhs", evaluations=8, refine=False, **QUICK)
    assert len(res.evaluations) == 8 and {e.branch for e in res.evaluations} == set(res.manifold.branches)
    for b in res.manifold.branches:  # 4 per branch, one in each quarter of α's range
        alpha = sorted(e.alpha[0] for e in res.evaluations if e.branch == b)
        assert np.array_equal(np.floor((np.array(alpha) + np.pi) / (2 * np.pi) * 4), np.arange(4))
    grid = rr.search_initial_pose(pb, "grid", grid_points=16, refine=False, **QUICK)
    assert res.best.cost <= 1.05 * grid.best.cost  # 8 solves about as good as 32 on this curve
    again = rr.search_initial_pose(pb, "lhs", evaluations=8, refine=False, **QUICK)
    assert [e.alpha for e in again.evaluations] == [e.alpha for e in res.evaluations]  # rng=0


# -- a method from elsewhere: one module, its own count, its plan fingerprinted -----------------------
def _plan(manifold, count, rng, skip_infeasible):
    return np.linspace(-np.pi, np.pi, count, endpoint=False)


def _run(runner, manifold, count, rng, plan):
    """``count`` rounds, each one α of the plan on every branch."""
    for a in plan:
        runner.run([(np.array([a]), b) for b in manifold.branches])


RINGS = Method(
    "rings",
    _run,
    counts="rounds",  # a count of its own: search_initial_pose(..., rounds=3)
    default=lambda manifold: 2,
    solves=lambda count, branches, dim: count * branches,
    plan=_plan,
    fingerprint=lambda plan: ("rings", np.asarray(plan)),
    refinement=None,
)


@pytest.fixture
def rings():
    register_method(RINGS)
    yield RINGS
    from redres.drivers.stage2 import methods

    methods._REGISTRY.pop("rings")  # a test's own registration, undone


def test_a_method_registered_elsewhere_brings_its_own_count_and_fingerprint(rings, paper_free):
    pb = paper_free.replace(N=20)
    assert "rounds" in count_names()
    res = rr.search_initial_pose(pb, "rings", rounds=3, **QUICK)
    assert res.method == "rings" and len(res.evaluations) == 3 * len(res.manifold.branches)
    assert res.best_origin == "evaluation"  # refinement=None
    assert SearchOptions(counts={"rounds": 3}).count(rings) == 3
    with pytest.raises(rr.InvalidOptionError, match="rounds must be an integer >= 2"):
        rr.search_initial_pose(pb, "rings", rounds=1, **QUICK)
    plan = _plan(res.manifold, 3, None, False)
    planned = search_fingerprint(pb, "direct", res.manifold, method=rings, plan=plan)
    assert planned != search_fingerprint(pb, "direct", res.manifold)


def test_a_count_no_method_has_is_refused(paper_free):
    with pytest.raises(rr.InvalidOptionError, match=r"no option.*'rounds'"):
        rr.search_initial_pose(paper_free, "grid", rounds=3, **QUICK)


def test_refines_is_deprecated_for_refinement():
    with pytest.warns(DeprecationWarning, match="refinement"):
        m = Method(
            "old", _run, counts="evaluations", default=lambda m: 2, solves=lambda c, b, d: c, refines="none"
        )
    assert m.refinement is None and m.refines is None
