"""Stage-2 methods are one module each (issue 28): found by their module, sized by their own count,
fingerprinted by what they plan, refined as they say.

The Latin hypercube here was a method of the package for one commit (``methods/lhs.py``, one file
and this test); measured against EP it found no better pose, so it lives on here as the example
of a method registered from another module: on the planar 4R (``planar_problem(4, True, N=40)``,
36 solves, two seeds) its best evaluation was 1.5956 / 1.6854 against EP's 1.6119 / 1.5492, on
``panda_problem()`` (24 evaluations, of which it solved 12 / 14, the others unreachable or
infeasible starts it does not redraw) 47.05 / 47.88 against 47.46 / 47.24; refined, all reached
the same answers (1.5329542, 45.119060) in about the same time (load 6–7).
"""

from __future__ import annotations

import numpy as np
import pytest

import redres as rr
from redres.drivers.stage2 import SearchOptions, methods
from redres.drivers.stage2.methods import Method, count_names, get_method, method_names, register_method
from redres.drivers.stage2.search import search_fingerprint

QUICK = dict(progress=False, finish=False, compiled=False)


# -- a Latin hypercube over the chart, as the one module of a method would define it ---------------
def latin_hypercube(count: int, dim: int, lo: float, hi: float, rng: np.random.Generator) -> np.ndarray:
    """``count`` points in [lo, hi)^dim, one in every stratum of every coordinate, shape (count, dim)."""
    strata = np.stack([rng.permutation(count) for _ in range(dim)], axis=1)
    return lo + (hi - lo) * (strata + rng.random((count, dim))) / count


def _lhs(runner, manifold, count: int, rng: np.random.Generator, plan) -> None:
    """A Latin hypercube of ``count`` points split over the branches, in batches (each warm-starts
    from the nearest α of the earlier batches)."""
    branches = manifold.branches
    cands = []
    for i, b in enumerate(branches):
        k = count // len(branches) + (i < count % len(branches))
        lo, hi = manifold.alpha_range(b)
        cands += [(a, b) for a in latin_hypercube(k, manifold.dim, lo, hi, rng)] if k else []
    for k in range(0, len(cands), runner.batch_size):
        runner.run(cands[k : k + runner.batch_size])


LHS = Method("lhs", _lhs, counts="evaluations", default=lambda manifold: 48, solves=lambda c, b, d: c, rank=5)


@pytest.fixture
def registered():
    """Register methods for one test, undone after it."""
    added = []

    def register(method: Method) -> Method:
        added.append(method.name)
        return register_method(method)

    yield register
    for name in added:
        methods._REGISTRY.pop(name)


def test_every_module_of_the_package_is_a_method():
    assert method_names() == ("grid", "ep", "cma", "sweep", "multistart")
    assert count_names() == ("grid_points", "evaluations", "starts")
    assert get_method("sweep").refinement is not get_method("grid").refinement  # its own: the minima
    assert get_method("multistart").refinement is None  # its solves optimize the pose already


def test_a_latin_hypercube_has_one_point_in_every_stratum():
    pts = latin_hypercube(7, 3, -np.pi, np.pi, np.random.default_rng(0))
    assert pts.shape == (7, 3) and np.all((pts >= -np.pi) & (pts < np.pi))
    strata = np.floor((pts + np.pi) / (2 * np.pi) * 7).astype(int)
    assert all(sorted(strata[:, j]) == list(range(7)) for j in range(3))


def test_lhs_searches_every_branch_with_its_count(registered, paper_free):
    registered(LHS)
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


def test_a_method_registered_elsewhere_brings_its_own_count_and_fingerprint(registered, paper_free):
    rings = registered(RINGS)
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
