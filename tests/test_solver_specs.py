"""What the drivers trust (issue 28): a solver's spec declares what it can do, and one name has one
meaning (the names of 0.4 warn for one release)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

import redres as rr
from redres._casadi import function_hash
from redres.drivers.feasible import hard_solver
from redres.drivers.stage2 import SelfMotionManifold
from redres.drivers.stage2.search import search_fingerprint
from redres.solvers.registry import DEFAULT_SOLVER, search_caps, solver_names

QUICK = dict(method="grid", grid_points=2, progress=False, refine=False, finish=False)


def test_the_built_in_solvers_declare_what_they_can_do():
    direct, indirect = rr.get_solver("direct"), rr.get_solver("indirect")
    assert DEFAULT_SOLVER == "direct"
    assert direct.free_initial_pose and direct.hard_constraints and direct.compiled_kernels
    assert not (indirect.free_initial_pose or indirect.hard_constraints or indirect.compiled_kernels)
    assert {"backend", "solver_options", "closure", "compiled"} <= set(direct.options)
    assert indirect.search_options == {"variant": "lbfgs"} and "variant" in indirect.options
    assert "direct" in solver_names(free_initial_pose=True) and "indirect" not in solver_names(
        free_initial_pose=True
    )
    assert direct.takes("max_iter") and not direct.takes("variant")
    with pytest.warns(DeprecationWarning, match="takes"):
        assert direct.accepts("compiled")


def test_a_capability_without_its_options_is_refused():
    direct = rr.get_solver("direct")
    with pytest.raises(rr.InvalidOptionError, match="compiled_kernels=True but not its option"):
        rr.register_solver(replace(direct, name="broken", options=tuple(set(direct.options) - {"compiled"})))
    with pytest.raises(rr.InvalidOptionError, match="warm_start"):
        rr.register_solver(replace(direct, name="broken", warm_start=("poses",)))
    assert "broken" not in solver_names()


def test_a_solver_without_kernels_is_never_given_compiled_nor_compiled_for(paper_free, monkeypatch):
    """The search asks the spec, not the function's signature: a wrapper ``f(*a, **k)`` that
    declares no compiled kernels gets no ``compiled=`` and nothing is compiled for it."""
    direct = rr.get_solver("direct")
    seen: list[dict] = []

    def spy(problem, **options):
        seen.append(options)
        return direct.solve(problem, **options)

    own = tuple(o for o in direct.options if o != "compiled")
    rr.register_solver(replace(direct, name="plain", solve=spy, options=own, compiled_kernels=False))
    try:
        compiled = []
        monkeypatch.setattr(rr.solvers.kernels, "ensure_kernels", lambda *a: compiled.append(a))
        res = rr.search_initial_pose(paper_free.replace(N=20), solver="plain", **QUICK)
        assert res.solver == "plain" and seen and not any("compiled" in o for o in seen) and not compiled
    finally:
        from redres.solvers import registry

        registry._REGISTRY.pop("plain")


def test_the_hard_fallback_is_the_solvers_own_or_the_defaults():
    direct, indirect = rr.get_solver("direct"), rr.get_solver("indirect")
    assert hard_solver(direct) is direct and hard_solver(indirect) is direct


def test_a_guess_is_what_the_solver_warm_starts_from(direct_free):
    direct = rr.get_solver("direct")
    assert direct.guess(direct_free) is direct_free and direct.guess(None) is None
    controls_only = replace(direct, warm_start=("controls",))
    assert controls_only.guess(direct_free) is direct_free.v


def test_search_fingerprints_of_the_built_in_solvers_are_those_of_0_4(paper_con):
    """A checkpoint written by 0.4 is resumed: its fingerprint held the caps of both solvers."""
    man = SelfMotionManifold(paper_con)

    def v04(solver, starts=None):  # redres 0.4's search_fingerprint
        chart = [man.reference, man.chart] if man.chart is not None else [c.poses for c in man.components]
        limits = {"direct": 300, "indirect": 1000}
        return function_hash(
            paper_con.fingerprint(), solver, json.dumps(limits, sort_keys=True), man.kind, np.asarray(man.x0),
            *[np.asarray(a, float) for a in chart],
            *(() if starts is None else ("multistart", 100, np.asarray(starts, float))),
        )  # fmt: skip

    starts = man.spread(4, rng=0)
    for solver in ("direct", "indirect"):
        assert search_fingerprint(paper_con, solver, man) == v04(solver)
    assert search_fingerprint(paper_con, "direct", man, method="multistart", plan=starts) == v04(
        "direct", starts
    )
    assert search_fingerprint(paper_con, "direct", man, starts=starts) == v04("direct", starts)
    assert search_caps("direct") == {"direct": 300, "indirect": 1000}


# -- one name, one meaning ------------------------------------------------------------------------
def test_periodic_is_now_closure(paper_con):
    pb = paper_con.replace(N=20)
    with pytest.warns(DeprecationWarning, match="periodic= is now closure="):
        old = rr.solve_direct(pb, periodic="exact")
    assert old.extras["closure"] == "exact"
    assert old.cost == rr.solve_direct(pb, closure="exact").cost
    with pytest.warns(DeprecationWarning, match="periodic= is now closure="):
        nlp = rr.build_direct(pb, "hard", periodic="exact")
    assert nlp.closure == "exact" and "periodicity" in dict(nlp.constraint_groups)
    with pytest.warns(DeprecationWarning, match="closure"):
        assert nlp.periodic == "exact"


def test_the_indirect_method_is_now_its_variant(paper_free):
    pb = paper_free.replace(N=20)
    with pytest.warns(DeprecationWarning, match="method= is now variant="):
        old = rr.solve_indirect(pb, method="armijo", max_iter=5)
    assert old.formulation == "armijo" == rr.solve_indirect(pb, "armijo", max_iter=5).formulation


def test_solution_method_is_now_formulation(direct_free, tmp_path):
    assert direct_free.formulation == "penalty" and direct_free.label == "direct:penalty"
    with pytest.warns(DeprecationWarning, match="formulation"):
        assert direct_free.method == "penalty"
    with pytest.warns(DeprecationWarning, match="formulation"):
        made = rr.Solution.from_controls(
            direct_free.problem, direct_free.v, solver="x", converged=True, status="converged", message="",
            method="mine",
        )  # fmt: skip
    assert made.formulation == "mine" and replace(made, cost=1.0).formulation == "mine"
    # a file of 0.4 holds it as "method"
    path = direct_free.save(tmp_path / "new.npz")
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays["meta"]))
    meta["method"] = meta.pop("formulation")
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "old.npz", **arrays)
    assert rr.Solution.load(tmp_path / "old.npz", direct_free.problem).formulation == "penalty"


def test_solve_feasible_takes_the_old_name_of_closure(paper_con):
    pb = paper_con.replace(N=20)
    with pytest.warns(DeprecationWarning, match="periodic= is now closure="):
        old = rr.solve_feasible(pb, periodic="exact", max_rounds=1, hard=False)
    new = rr.solve_feasible(pb, closure="exact", max_rounds=1, hard=False)
    assert old.extras["closure"] == new.extras["closure"] == "exact" and old.cost == new.cost
