"""The fast paths of issue 15 give the plain path's numbers.

- closed-form Jacobians (PlanarArm, DH and URDF chains) against autodiff of the kinematics;
- the model's one-Cholesky joint rate against J⁺ẋ + (I − J⁺J)u; CSE on and off;
- compiled interval kernels (redres.solvers.kernels) against the interpreted NLP: the same Q*, and a
  corrupted, stale or wrong cache entry is never used; no compiler: the interpreted path with
  a one-line note.

The kernels are compiled at -O0 here (a few seconds for the paper's example; the default -O1
takes about 5 s of CPU for it).
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import redres as rr
from redres.exceptions import InvalidOptionError
from redres.model.symbolic import model as model_module
from redres.model.tasks.rotations import vee
from redres.solvers import kernels
from redres.solvers.kernels import build as kernel_build
from redres.solvers.kernels import cache as kernel_cache
from redres.solvers.kernels import store as kernel_store

DATA = Path(__file__).parent / "data"
TEST_FLAGS = ("-O0", "-fPIC", "-shared")
needs_cc = pytest.mark.skipif(kernel_build.find_compiler() is None, reason="no C compiler")


def _autodiff_jacobian(robot, orientation: bool) -> ca.Function:
    th = ca.SX.sym("th", robot.n)
    J = ca.jacobian(robot.forward_kinematics(th), th)
    if orientation:
        R = robot.rotation(th)
        Jw = [vee(ca.jacobian(ca.vec(R), th[i]).reshape((3, 3)) @ R.T) for i in range(robot.n)]
        J = ca.vertcat(J, ca.horzcat(*Jw))
    return ca.Function("J", [th], [J])


@pytest.mark.parametrize(
    "make",
    [
        lambda: rr.PlanarArm([3.0, 2.5, 2.0], base=(0.3, -0.2)),
        rr.examples.panda,  # modified DH
        lambda: rr.SerialChain.from_dh(
            a=[0.1, 0.4, 0.0, 0.0, 0.0, 0.0],
            d=[0.3, 0.0, 0.0, 0.4, 0.0, 0.1],
            alpha=[-np.pi / 2, 0.0, np.pi / 2, -np.pi / 2, np.pi / 2, 0.0],
            offset=[0.0, 0.2, 0.0, 0.0, -0.1, 0.0],
            tool_d=0.05,
            base=np.array([[0.0, -1, 0, 0.1], [1, 0, 0, 0], [0, 0, 1, 0.2], [0, 0, 0, 1]]),
        ),
        # a URDF with a prismatic joint and axes other than z
        lambda: rr.SerialChain.from_urdf(DATA / "urdf" / "ros_arm.urdf", end_effector="tool"),
    ],
    ids=["planar", "panda", "standard-dh", "urdf"],
)
def test_closed_form_jacobian_equals_autodiff(make):
    robot = make()
    spatial = isinstance(robot, rr.SerialChain)
    ref = _autodiff_jacobian(robot, orientation=spatial)
    rng = np.random.default_rng(3)
    for th in rng.uniform(-2.5, 2.5, (20, robot.n)):
        J = np.array(ref(th))
        scale = np.abs(J).max()
        np.testing.assert_allclose(robot.geometric_jacobian(th, orientation=spatial), J, atol=1e-14 * scale)
        np.testing.assert_allclose(robot.jacobian(th), J[: robot.dim], atol=1e-14 * scale)
    # fewer instructions than autodiff through the kinematics (panda: 755 -> 291)
    th = ca.SX.sym("th", robot.n)
    closed = ca.Function("c", [th], [robot.geometric_jacobian(th, orientation=spatial)])
    assert closed.n_instructions() <= ref.n_instructions()


def test_a_generic_robot_has_no_closed_form_and_the_same_problem_gives_the_same_cost(paper_free):
    """A points-only Robot (autodiff Jacobian, no closed form) solves to the PlanarArm's Q*."""
    arm = paper_free.robot
    generic = rr.Robot(arm.points_function, "ee", aliases={"link2_end": "joint3"})
    assert generic.geometric_jacobian(np.zeros(3)) is None
    a = rr.solve_direct(paper_free)
    b = rr.solve_direct(paper_free.replace(robot=generic))
    assert a.iterations == b.iterations
    assert b.cost == pytest.approx(a.cost, rel=1e-9)


def test_joint_rate_and_projector_equal_the_pseudoinverse_formulas(paper_con):
    """g = u + Jᵀ(JJᵀ+λ²I)⁻¹(ẋ − Ju) is J⁺ẋ + (I − J⁺J)u; P u; J⁺ itself (one Cholesky factor)."""
    for damping in (0.0, 0.05):
        pb = paper_con.replace(damping=damping)
        m = pb.model
        rng = np.random.default_rng(1)
        points = rng.uniform(-2, 2, (10, 3)), rng.normal(size=(10, 3)), rng.uniform(0, 1, 10)
        for th, u, t in zip(*points, strict=True):
            J = np.array(m.jacobian(th))
            Jp = J.T @ np.linalg.inv(J @ J.T + damping**2 * np.eye(2))
            xdot = np.array(pb.task.velocity(t)).ravel()
            np.testing.assert_allclose(np.array(m.pinv(th)), Jp, rtol=1e-11, atol=1e-13)
            g = Jp @ xdot + (np.eye(3) - Jp @ J) @ u
            np.testing.assert_allclose(np.array(m.joint_rate(th, u, t)).ravel(), g, rtol=1e-11, atol=1e-12)
            np.testing.assert_allclose(np.array(m.project(th, u)).ravel(), u - Jp @ J @ u, atol=1e-12)


@pytest.mark.parametrize("constraints", [False, True], ids=["free", "constrained"])
def test_cse_gives_the_same_optimum(constraints, monkeypatch):
    """The model's Functions with and without common subexpression elimination: the same Q*."""
    with_cse = rr.solve_direct(rr.examples.paper_problem(constraints))
    monkeypatch.setattr(model_module, "FUNCTION_OPTIONS", {})
    plain_problem = rr.examples.paper_problem(constraints)
    assert plain_problem.model.step.n_instructions() > 1.2 * with_cse.problem.model.step.n_instructions()
    plain = rr.solve_direct(plain_problem)
    assert plain.iterations == with_cse.iterations
    assert plain.cost == pytest.approx(with_cse.cost, rel=1e-9)


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
@pytest.mark.parametrize("constraints", [False, True], ids=["free", "constrained"])
def test_the_nlp_expanded_to_sx_gives_the_same_optimum(constraints):
    pb = rr.examples.paper_problem(constraints)
    plain = rr.solve_direct(pb, compiled=False)
    expanded = rr.solve_direct(pb, expand=True)
    assert rr.build_direct(pb, expand=True).nlpsol.name() == "redres_direct"  # never on kernels
    assert expanded.iterations == plain.iterations
    assert expanded.cost == pytest.approx(plain.cost, rel=1e-9)


def test_lazy_functions_are_built_on_first_use(paper_free):
    m = rr.examples.paper_problem(False).model
    assert "adjoint_step" not in m.__dict__ and "sample_constraints" not in m.__dict__
    assert m.adjoint_step.name() == "adjoint_step" and "adjoint_step" in m.__dict__
    g = m.gradient(paper_free.theta0, np.zeros((m.N + 1, m.redundancy)))
    assert np.isfinite(g.value) and g.controls.shape == (m.N + 1, 1)


# -- compiled kernels ---------------------------------------------------------------------------
@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache directory, -O0 kernels, fresh one-line notes."""
    monkeypatch.setenv("REDRES_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(kernel_build, "FLAGS", TEST_FLAGS)
    monkeypatch.setattr(kernel_store, "_noted", set())
    monkeypatch.setattr(kernel_cache, "_failed", set())
    return tmp_path / "cache"


@pytest.fixture(scope="module")
def compiled_paper(tmp_path_factory):
    """A cache holding the -O0 kernels of both paper variants, compiled once in a child process."""
    d = tmp_path_factory.mktemp("compiled")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("REDRES_CACHE", str(d))
        mp.setattr(kernel_build, "FLAGS", TEST_FLAGS)
        for constraints in (True, False):
            _compile_in_background(rr.examples.paper_problem(constraints))
    return d


@pytest.fixture
def warm(cache, compiled_paper):
    """``cache`` filled with a copy of :func:`compiled_paper` (this process has mapped none of it)."""
    shutil.copytree(compiled_paper, cache)
    return cache


def _solve(constraints: bool, mode: str, monkeypatch, **kw):
    """solve_direct on a fresh paper problem (its own model and NLP) in $REDRES_COMPILED mode."""
    monkeypatch.setenv("REDRES_COMPILED", mode)
    pb = rr.examples.paper_problem(constraints)
    sol = rr.solve_direct(pb, **kw)
    return sol, rr.build_direct(pb, **kw).nlpsol.name()


def _compile_in_background(problem) -> Path:
    """Compile in a child process (so that this process never maps the library) and wait."""
    job = kernel_cache.compile_kernels(problem, background=True, flags=TEST_FLAGS)
    assert job.wait(timeout=300) == 0, (kernel_store.cache_dir() / "compile.log").read_text()
    meta = kernel_cache.entry_path(problem)
    assert meta.exists()
    return meta


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
@needs_cc
@pytest.mark.parametrize("constraints", [False, True], ids=["free", "constrained"])
def test_compiled_kernels_give_the_same_optimum(constraints, warm, monkeypatch):
    plain, name = _solve(constraints, "0", monkeypatch)
    assert name == "redres_direct"
    so = kernel_cache.compile_kernels(rr.examples.paper_problem(constraints))  # found, not compiled again
    assert so.exists() and so.parent == warm
    meta = json.loads(kernel_cache.entry_path(rr.examples.paper_problem(constraints)).read_text())
    assert meta["files"]["so"]["sha256"].startswith(so.name.split("-")[-1][:-3])
    assert meta["material"]["flags"] == list(TEST_FLAGS)
    for mode in ("auto", "1"):  # a warm cache is used by default
        fast, name = _solve(constraints, mode, monkeypatch)
        assert name == "redres_direct_kernels"
        assert fast.status == "converged" and fast.iterations == plain.iterations
        assert fast.cost == pytest.approx(plain.cost, rel=1e-9)
    # a free initial pose: a nonlinear constraint outside the intervals (CasADi's derivatives there)
    a, _ = _solve(constraints, "0", monkeypatch, free_initial_pose=True)
    b, name = _solve(constraints, "auto", monkeypatch, free_initial_pose=True)
    assert name == "redres_direct_kernels" and b.iterations == a.iterations
    assert b.cost == pytest.approx(a.cost, rel=1e-9)
    # an exact periodicity keeps CasADi's derivatives: IPOPT's runs there are unstable (83 vs 85
    # iterations, Q* 3e-5 apart, from derivatives that agree to 1e-15; unconstrained, CasADi's
    # stops after 146 with Error_In_Step_Computation)
    monkeypatch.setenv("REDRES_COMPILED", "auto")
    exact = rr.build_direct(rr.examples.paper_problem(constraints), closure="exact")
    assert exact.nlpsol.name() == "redres_direct"


@needs_cc
@pytest.mark.parametrize(
    "kw", [{}, {"free_initial_pose": True}, {"closure": "exact"}], ids=["fixed", "free-pose", "exact"]
)
@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine (with its fixture)
def test_the_kernel_nlp_has_casadis_values_and_sparsity(kw, warm):
    """What IPOPT evaluates (f, g, ∇f, ∂g/∂w, the Lagrangian's Hessian) on both NLPs at a random
    point: the same values to 1e-13 and the same sparsity (so that MUMPS pivots alike)."""
    pb = rr.examples.paper_problem(True)
    args = ("penalty", kw.get("closure", "penalty"), kw.get("free_initial_pose", False))
    plain = rr.build_direct(pb, *args, compiled=False).nlpsol
    fast = rr.build_direct(pb, *args, compiled=None)
    assert fast.nlpsol.name() == ("redres_direct" if kw.get("closure") else "redres_direct_kernels")
    rng = np.random.default_rng(5)
    th, te, _ = pb.model.rollout(pb.theta0, np.zeros((pb.N + 1, 1)))
    x = np.array(fast.pack(th.T, te[None, :], rng.normal(0, 0.3, (1, pb.N + 1)))).ravel()
    x += rng.normal(0, 0.01, x.size)
    lam_g = rng.normal(size=fast.lbg.size)
    for name, inputs in [
        ("nlp_f", [x, []]),
        ("nlp_g", [x, []]),
        ("nlp_grad_f", [x, []]),
        ("nlp_jac_g", [x, []]),
        ("nlp_hess_l", [x, [], 0.7, lam_g]),
    ]:
        for a, b in zip(
            plain.get_function(name).call(inputs), fast.nlpsol.get_function(name).call(inputs), strict=True
        ):
            assert a.sparsity() == b.sparsity(), name
            scale = max(1.0, float(np.abs(np.array(a)).max()))
            assert np.abs(np.array(a) - np.array(b)).max() <= 1e-13 * scale, name


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine (with its fixture)
@needs_cc
def test_a_cold_cache_compiles_only_when_asked(cache, monkeypatch):
    _, name = _solve(True, "auto", monkeypatch)
    assert name == "redres_direct" and not cache.exists()  # auto: nothing compiled
    _, name = _solve(True, "1", monkeypatch)  # True: compiled now
    assert name == "redres_direct_kernels" and len(list(cache.glob("*.so"))) == 1


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine (with its fixture)
@needs_cc
def test_a_corrupted_entry_is_rebuilt_never_used(warm, monkeypatch):
    meta = kernel_cache.entry_path(rr.examples.paper_problem(True))
    so = warm / json.loads(meta.read_text())["files"]["so"]["name"]
    so.write_bytes(b"\x7fELF garbage" + bytes(range(256)) * 64)  # not mapped by this process
    with pytest.warns(UserWarning, match="discarded the cached kernels.*sha256"):
        plain, name = _solve(True, "auto", monkeypatch)
    assert name == "redres_direct" and not meta.exists() and not so.exists()
    fast, name = _solve(True, "1", monkeypatch)  # rebuilt
    assert name == "redres_direct_kernels" and meta.exists()
    assert fast.cost == pytest.approx(plain.cost, rel=1e-9)


@needs_cc
def test_a_stale_entry_is_rebuilt_never_used(warm, monkeypatch):
    pb = rr.examples.paper_problem(True)
    meta = kernel_cache.entry_path(pb)
    entry = json.loads(meta.read_text())
    entry["material"]["fingerprint"] = "0123456789abcdef"  # another problem's
    meta.write_text(json.dumps(entry))
    with pytest.warns(UserWarning, match="stale"):
        assert kernel_cache.load_kernels(pb) is None
    assert not meta.exists()
    fast, name = _solve(True, "1", monkeypatch)
    assert name == "redres_direct_kernels" and meta.exists() and fast.status == "converged"


@needs_cc
def test_another_problems_library_under_this_key_fails_the_random_point_check(warm, monkeypatch):
    """A valid library whose metadata were made to match: its values disagree, it is not used."""
    pb, other = rr.examples.paper_problem(True), rr.examples.paper_problem(False)
    meta, meta_other = kernel_cache.entry_path(pb), kernel_cache.entry_path(other)
    entry, entry_other = json.loads(meta.read_text()), json.loads(meta_other.read_text())
    so = warm / entry["files"]["so"]["name"]
    so.unlink()
    (warm / entry_other["files"]["so"]["name"]).rename(so)
    entry["files"]["so"]["sha256"] = entry_other["files"]["so"]["sha256"]
    meta.write_text(json.dumps(entry))
    with pytest.warns(UserWarning, match="disagree with the interpreted"):
        assert kernel_cache.load_kernels(pb) is None
    assert not meta.exists()


def test_no_compiler_falls_back_to_the_interpreted_path_with_one_note(cache, monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))  # an empty directory: no gcc, cc, clang
    monkeypatch.delenv("CC", raising=False)
    assert kernel_build.find_compiler() is None
    pb = rr.examples.paper_problem(False)
    with pytest.warns(UserWarning, match="no C compiler") as notes:
        assert kernel_cache.compile_kernels(pb) is None
        sol, name = _solve(False, "1", monkeypatch)
    assert len([w for w in notes if "no C compiler" in str(w.message)]) == 1  # once
    assert name == "redres_direct" and sol.status == "converged"
    assert sol.cost == pytest.approx(2.164701, abs=5e-6)


def test_kernels_too_large_to_compile_are_not_compiled(cache, monkeypatch):
    monkeypatch.setattr(kernel_cache, "MAX_KERNEL_SIZE", 100)  # the paper step has 534 (unconstrained)
    with pytest.warns(UserWarning, match="too large to compile"):
        assert kernel_cache.compile_kernels(rr.examples.paper_problem(False)) is None
    assert not cache.exists()


def test_bad_mode_is_refused(monkeypatch):
    monkeypatch.setenv("REDRES_COMPILED", "sometimes")
    with pytest.raises(InvalidOptionError, match="REDRES_COMPILED"):
        kernel_store.resolve_mode(None)
    with pytest.raises(InvalidOptionError, match="compiled must be"):
        kernel_store.resolve_mode("yes")
    monkeypatch.setenv("REDRES_COMPILED", "off")
    assert kernel_store.resolve_mode(None) is False and kernel_store.resolve_mode(True) is True


@needs_cc
def test_one_problem_switches_to_the_kernels_once_they_are_compiled(cache, monkeypatch):
    """The model keeps one NLP per option set and cache state: compile_kernels is seen at once,
    compiled=False keeps the interpreted NLP, and both give the same optimum."""
    monkeypatch.delenv("REDRES_COMPILED", raising=False)
    pb = rr.examples.paper_problem(True)
    assert rr.build_direct(pb).nlpsol.name() == "redres_direct"  # auto on a cold cache
    plain = rr.solve_direct(pb)
    assert rr.compile_kernels(pb).exists()
    assert rr.build_direct(pb).nlpsol.name() == "redres_direct_kernels"
    assert rr.build_direct(pb, compiled=False).nlpsol.name() == "redres_direct"
    fast = rr.solve_direct(pb)
    assert fast.iterations == plain.iterations and fast.cost == pytest.approx(plain.cost, rel=1e-9)
    assert rr.solve_direct(pb, compiled=False).cost == pytest.approx(plain.cost, rel=1e-12)
    with pytest.raises(InvalidOptionError, match="compiled must be"):
        rr.solve_direct(pb, compiled="yes")


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
@needs_cc
def test_stage_2_compiles_when_it_pays_off_and_compiled_false_solves_interpreted(cache, monkeypatch):
    """A search compiles its kernels first when asked, or when its solves are estimated to cost
    more than the compile; compiled=False solves every evaluation interpreted even when cached."""
    from dataclasses import replace

    monkeypatch.delenv("REDRES_COMPILED", raising=False)
    seen = []
    spec = rr.get_solver("direct")
    plain_solve = spec.solve
    rr.register_solver(
        replace(spec, solve=lambda *a, **k: seen.append(k.get("compiled")) or plain_solve(*a, **k))
    )
    pb = rr.examples.paper_problem(False)
    kw = dict(method="grid", refine=False, progress=False)
    assert not kernel_cache.compile_pays_off(pb, 2) and kernel_cache.compile_pays_off(pb, 144)
    rr.search_initial_pose(pb, grid_points=2, **kw)  # two solves: not worth a compile
    assert not kernel_cache.entry_path(pb).exists()
    res = rr.search_initial_pose(pb, grid_points=2, compiled=True, **kw)
    assert kernel_cache.entry_path(pb).exists() and res.best.converged
    assert repr(res).startswith("SearchResult(method='grid'") and len(repr(res)) < 300  # not every evaluation
    seen.clear()
    rr.search_initial_pose(pb, grid_points=2, compiled=False, **kw)
    assert seen and set(seen) == {False}
    with pytest.raises(InvalidOptionError, match="compiled must be"):
        rr.search_initial_pose(pb, "grid", grid_points=2, compiled=1)
    rr.register_solver(spec)


@needs_cc
def test_a_build_after_a_discarded_entry_uses_the_rebuilt_kernels(warm, monkeypatch):
    """The memo of a build that found a corrupted entry (and ran interpreted) is not reused once
    compiled=True or compile_kernels has rebuilt the entry."""
    monkeypatch.delenv("REDRES_COMPILED", raising=False)
    pb = rr.examples.paper_problem(True)
    meta = kernel_cache.entry_path(pb)
    so = warm / json.loads(meta.read_text())["files"]["so"]["name"]
    so.write_bytes(b"\x7fELF garbage" * 64)
    with pytest.warns(UserWarning, match="discarded the cached kernels.*compile_kernels"):
        assert rr.build_direct(pb).nlpsol.name() == "redres_direct"
    assert rr.build_direct(pb, compiled=True).nlpsol.name() == "redres_direct_kernels"  # rebuilt
    assert rr.build_direct(pb).nlpsol.name() == "redres_direct_kernels"


@needs_cc
def test_kernel_threads_give_the_same_optimum_and_workers_default_to_one(warm, monkeypatch):
    monkeypatch.delenv("REDRES_THREADS", raising=False)
    monkeypatch.delenv("REDRES_COMPILED", raising=False)
    pb = rr.examples.paper_problem(True)
    one, two = (rr.solve_direct(pb, threads=k) for k in (1, 2))
    assert one.iterations == two.iterations and two.cost == pytest.approx(one.cost, rel=1e-12)
    assert rr.build_direct(pb, threads=2).nlpsol.name() == "redres_direct_kernels"
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(1) as ex:  # a worker thread: stage 2 parallelizes over solves
        assert ex.submit(kernels.resolve_threads, None).result() == 1
    monkeypatch.setenv("REDRES_THREADS", "3")
    assert kernels.resolve_threads(None) == 3
    for bad in (0, 1.5, True, "two", "2"):
        with pytest.raises(InvalidOptionError, match="threads"):
            kernels.resolve_threads(bad)
    monkeypatch.setenv("REDRES_THREADS", "zero")
    with pytest.raises(InvalidOptionError, match="REDRES_THREADS"):
        rr.solve_direct(pb)


def test_the_interpreted_step_runs_on_every_core_whatever_the_load(monkeypatch):
    monkeypatch.delenv("REDRES_THREADS", raising=False)
    monkeypatch.setattr(os, "getloadavg", lambda: (50.0, 50.0, 50.0))  # a busy machine
    cores = min(len(os.sched_getaffinity(0)), 8)
    assert kernels.resolve_threads(None, 100, coarse=True) == cores  # milliseconds per interval
    assert kernels.resolve_threads(None, 100) == 1  # the compiled kernels' microseconds: not here
    assert kernels.resolve_threads(None, 20, coarse=True) == 1  # too few intervals
    pb = rr.examples.panda_problem(N=48)
    one, two = (rr.solve_direct(pb, threads=k, compiled=False, max_iter=3) for k in (1, 2))
    assert two.extras["kernels"] is False and one.iterations == two.iterations
    np.testing.assert_array_equal(one.v, two.v)  # the same iterates, bit for bit


def test_a_cc_that_is_not_found_is_named_and_the_cache_dir_expands_the_home(monkeypatch):
    monkeypatch.setattr(kernel_store, "_noted", set())
    monkeypatch.setattr(kernel_cache, "_failed", set())
    monkeypatch.setenv("REDRES_CACHE", "~/redres-cache")
    assert kernel_store.cache_dir() == Path.home() / "redres-cache"
    monkeypatch.setenv("CC", "/nonexistent/cc")
    if shutil.which("gcc") or shutil.which("cc") or shutil.which("clang"):
        with pytest.warns(UserWarning, match=r"\$CC = '/nonexistent/cc' is not a command"):
            assert kernel_build.find_compiler() is not None


def test_a_failing_code_generation_is_a_note_and_the_solve_runs_interpreted(cache, monkeypatch):
    def broken(problem):
        raise RuntimeError("codegen exploded")

    monkeypatch.setattr(kernel_build, "kernel_functions", broken)
    pb = rr.examples.paper_problem(False)
    with pytest.warns(UserWarning, match="generating the kernels failed.*codegen exploded"):
        assert rr.compile_kernels(pb) is None
        sol = rr.solve_direct(pb, compiled=True)
    assert rr.build_direct(pb, compiled=True).nlpsol.name() == "redres_direct" and sol.converged


@needs_cc
@pytest.mark.parametrize("constraints", [False, True], ids=["free", "constrained"])
def test_a_process_finding_the_entry_builds_nothing_symbolic(constraints, warm, monkeypatch):
    """From the cached entry: the model restored (not built), no SX symbol and no SX Function made
    before, during or after the solve (its Solution and verdict included); every number equal to
    the interpreted path's to 1e-9."""
    monkeypatch.delenv("REDRES_COMPILED", raising=False)
    pb = rr.examples.paper_problem(constraints)  # a Problem is made of SX expressions; from here on none
    kernel_cache.entry_path(pb)  # the key: Problem.fingerprint hashes each obstacle's SX residual, once
    made = {"SX.sym": 0, "SX Function": 0, "deserialized": 0}
    sym, init, deserialize = ca.SX.sym, ca.Function.__init__, ca.Function.deserialize

    def counting_sym(*a, **k):
        made["SX.sym"] += 1
        return sym(*a, **k)

    def counting_init(self, *a, **k):
        if len(a) > 1 and any(isinstance(x, ca.SX) for x in a[1]):
            made["SX Function"] += 1
        return init(self, *a, **k)

    def counting_deserialize(*a, **k):
        made["deserialized"] += 1
        return deserialize(*a, **k)

    monkeypatch.setattr(ca.SX, "sym", counting_sym)
    monkeypatch.setattr(ca.Function, "__init__", counting_init)
    monkeypatch.setattr(ca.Function, "deserialize", counting_deserialize)
    fast = rr.solve_direct(pb)
    verdict = fast.verdict
    assert pb.model.restored  # from the entry
    assert rr.build_direct(pb).nlpsol.name() == "redres_direct_kernels"
    assert made["SX.sym"] == 0 and made["SX Function"] == 0, made
    assert 0 < made["deserialized"] <= 4, made  # D, the basis, det(JJᵀ)
    # the Solution's sampling and its verdict run on the library's compiled Functions
    for key in (("sampler", 1, False, False), ("verdict_measures",)):
        assert pb.model.numeric(key, None).class_name() == "External", key
    monkeypatch.undo()
    monkeypatch.setenv("REDRES_COMPILED", "0")  # the cache is not read: the model is built
    plain_pb = rr.examples.paper_problem(constraints)
    plain = rr.solve_direct(plain_pb)
    assert not plain_pb.model.restored and plain.iterations == fast.iterations
    assert fast.cost == pytest.approx(plain.cost, rel=1e-9)
    np.testing.assert_allclose(fast.theta, plain.theta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.v, plain.v, rtol=0, atol=1e-9)
    assert verdict.feasible == plain.verdict.feasible
    for name, value in verdict.violations().items():
        assert value == pytest.approx(plain.verdict.violations()[name], rel=1e-9, abs=1e-12)


@needs_cc
def test_a_solve_starts_no_background_compile_while_another_runs(cache, monkeypatch):
    monkeypatch.setattr(kernel_cache, "_started", set())
    monkeypatch.delenv("REDRES_BACKGROUND_COMPILE", raising=False)
    started = []
    monkeypatch.setattr(
        kernel_cache, "compile_in_background", lambda pb, force, flags: started.append(pb) or pb
    )
    cache.mkdir(mode=0o700)
    other = cache / ("0" * 32 + ".lock")  # another entry's compile, in this process or another
    other.touch(mode=0o600)
    pb = rr.examples.paper_problem(False)
    assert kernel_cache.compile_running() and kernel_cache.start_background_compile(pb) is None
    old = time.time() - kernel_build.compile_timeout() - 120
    os.utime(other, (old, old))  # a lock its compile outlived (killed): not a running compile
    assert not kernel_cache.compile_running()
    assert kernel_cache.start_background_compile(pb) is pb and started == [pb]  # started now
    assert kernel_cache.start_background_compile(pb) is None and started == [pb]  # once per process


@needs_cc
@pytest.mark.slow  # a compile (-O0, ~1 s) and four solves: ~3 s
def test_a_first_solve_starts_the_compile_in_the_background_and_the_next_uses_it(cache, monkeypatch):
    """On a cold cache (auto mode) the first solve runs interpreted and starts one background compile
    (``$REDRES_BACKGROUND_COMPILE=0`` turns it off); the next solve of the problem uses the kernels."""
    monkeypatch.delenv("REDRES_COMPILED", raising=False)
    monkeypatch.setattr(kernel_cache, "_started", set())
    monkeypatch.setattr(kernel_cache, "BACKGROUND", [])
    pb = rr.examples.paper_problem(False)
    monkeypatch.setenv("REDRES_BACKGROUND_COMPILE", "0")
    rr.solve_direct(pb)
    assert not kernel_cache.BACKGROUND and not cache.exists()
    monkeypatch.setenv("REDRES_BACKGROUND_COMPILE", "1")
    pb = rr.examples.paper_problem(False)  # its own model (a model keeps the NLP it built)
    first = rr.solve_direct(pb)
    assert not first.extras["kernels"] and len(kernel_cache.BACKGROUND) == 1
    rr.solve_direct(rr.examples.paper_problem(False))  # compiling: never a second compile of it
    assert len(kernel_cache.BACKGROUND) == 1
    assert kernel_cache.BACKGROUND[0].wait(timeout=300) == 0, (cache / "compile.log").read_text()
    second = rr.solve_direct(pb)
    assert second.extras["kernels"] and second.cost == pytest.approx(first.cost, rel=1e-9)


@needs_cc
@pytest.mark.slow  # a compile (-O0, ~1 s) and two solves at N = 200: ~4 s
def test_a_long_cold_solve_compiles_the_quick_entry_first_and_the_full_one_after(cache, monkeypatch):
    """A cold solve estimated long (10 interpreted iterations >= 1.5x the -O0 compile: N >= 172 on
    the constants) compiles the quick -O0 entry first and runs on it, then starts the -O1 compile
    in the background; a short one runs interpreted; with automatic compiles off, never."""
    monkeypatch.delenv("REDRES_COMPILED", raising=False)
    monkeypatch.setattr(kernel_build, "FLAGS", ("-O1", "-fPIC", "-shared"))  # the full entry's key
    started = []
    monkeypatch.setattr(kernels, "start_background_compile", started.append)
    short, long = (rr.examples.paper_problem(False, N=N) for N in (100, 200))
    monkeypatch.setenv("REDRES_BACKGROUND_COMPILE", "0")
    assert not kernel_cache.compile_first(long)
    monkeypatch.setenv("REDRES_BACKGROUND_COMPILE", "1")
    assert not kernel_cache.compile_first(short) and kernel_cache.compile_first(long)
    sol = rr.solve_direct(long)
    assert sol.extras["kernels"] and started == [long]
    assert kernel_cache.load_kernels(long, kernel_build.QUICK_FLAGS).quick
    assert kernel_cache.load_kernels(long) is None  # the full entry: compiled in the background
    assert kernel_cache.kernels_for(long).quick  # found in the cache until the full entry is there
    monkeypatch.setenv("REDRES_COMPILED", "0")
    plain = rr.solve_direct(rr.examples.paper_problem(False, N=200))
    assert sol.iterations == plain.iterations and sol.cost == pytest.approx(plain.cost, rel=1e-9)
