r"""Stage 2 (Section 4.2): the initial pose of globally least cost on the self-motion manifold.

Q*_min(α) is the stage-1 optimum from θ(t₀) = θ(α). :func:`search_initial_pose` evaluates it
over Γ(x(t₀)) by one of the registered methods (:mod:`redres.drivers.stage2.methods`), then
refines the best pose(s) (:mod:`redres.drivers.stage2.refine`). The runner (warm starts,
executors, retries) is :mod:`redres.drivers.stage2.runner`, the checkpoint file (one JSON line
per finished evaluation, reused by a rerun) :mod:`redres.drivers.stage2.checkpoint`.

What a search computes is a :class:`SearchOptions`, where it runs an :class:`Execution`; both
may be given as objects, dicts, or flat keywords of :func:`search_initial_pose`.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import sys
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np

from ... import _checks
from ..._format import duration
from ..._interrupts import is_interrupt, sigint_guard
from ...exceptions import InvalidOptionError, MissingDependencyError, SearchError
from ...model.kinematics import function_hash
from ...model.problem import Problem
from ...results.solution import Solution
from ...solvers.kernel_cache import ensure_kernels, resolve_mode
from ...solvers.registry import get_solver
from . import cma, ep, grid, multistart, sweep  # noqa: F401  (each registers its method)
from .checkpoint import Checkpoint, Evaluation
from .cluster import SHIP, dispatch, worker_summary
from .manifold import SelfMotionManifold
from .methods import Method, get_method, method_names
from .refine import refine, solution_of
from .runner import Runner, ignore_per_start_warnings
from .sweep import local_minima

__all__ = ["MAX_EVALUATIONS", "Execution", "SearchOptions", "SearchResult", "search_initial_pose"]

#: Local minima of a sweep refined by the free-initial-pose solve (in parallel on the executor):
#: at most this many, and only those within this relative margin of the best cost.
SWEEP_REFINE = 3
SWEEP_REFINE_WITHIN = 0.1
#: Most stage-1 solves a search may ask for (grid: branches × points^(n − m)); a larger search
#: is refused before any work, with the count and a time estimate in the message.
MAX_EVALUATIONS = 100_000


@dataclass(frozen=True)
class SearchOptions:
    """What a stage-2 search computes (every field changes its result).

    Attributes:
        grid_points: ``grid``: points per branch (n − m = 1, default 72) or per dimension
            (n − m >= 2, default 6).
        evaluations: ``ep``, ``cma``: stage-1 solves (default 48); ``sweep``: about this many
            (default 16).
        starts: ``multistart``: start poses, one free-initial-pose solve each (default 24).
        rng: Random state of EP, CMA-ES and the multistart's spread set: an int seed or a
            ``numpy.random.Generator``; the search is deterministic for an int.
        solver: The registered stage-1 solver (:mod:`redres.solvers`): ``"direct"`` (IPOPT) or
            ``"indirect"`` (L-BFGS on the discrete adjoint).
        refine: Polish the best pose (the free-initial-pose solve, or descent along Γ).
        skip_infeasible: Do not solve from poses outside the joint limits or inside an obstacle
            (recorded with status ``infeasible start``; EP re-draws them). Default: True when
            the problem penalizes the state constraints. Such starts cost 1e3–1e10 on the
            paper's example and most hit IPOPT's iteration limit.
        compiled: With a solver that takes it (direct), compile the problem's interval kernels
            before the search: None (default) when their estimated saving exceeds the compile
            (:func:`redres.solvers.kernel_cache.compile_pays_off`), True always when not cached,
            False (or ``$REDRES_COMPILED=0``) never, every solve interpreted.
        manifold: The :class:`~redres.SelfMotionManifold` to search; default
            ``SelfMotionManifold(problem)``.
        batch_size: Evaluations per batch of the grid (warm starts come from earlier batches).
    """

    grid_points: int | None = None
    evaluations: int | None = None
    starts: int | None = None
    rng: int | np.random.Generator = 0
    solver: str = "direct"
    refine: bool = True
    skip_infeasible: bool | None = None
    compiled: bool | None = None
    manifold: SelfMotionManifold | None = None
    batch_size: int = 8

    def count(self, method: Method) -> int | None:
        """The number the method counts (``grid_points``, ``evaluations`` or ``starts``), if given."""
        return getattr(self, method.counts)


@dataclass(frozen=True)
class Execution:
    """Where and how a stage-2 search runs (nothing here changes its result).

    Attributes:
        executor: A ``concurrent.futures.Executor`` (``ProcessPoolExecutor``, dask's
            ``Client.get_executor()``) to run the solves; None runs them here.
        checkpoint: A JSON-lines file; finished evaluations are appended as they finish and
            reused on a rerun.
        progress: Show a progress bar (tqdm, when installed): True always, False never, None
            (or ``"auto"``) only when standard error is a terminal.
        callback: Called with each finished :class:`~redres.Evaluation`.
        ship_kernels: How the compiled kernels reach the executor's workers
            (:mod:`redres.drivers.stage2.cluster`): ``"auto"`` (a worker plugin on dask, nothing
            on a process pool of this host, with every task otherwise), ``"plugin"``,
            ``"tasks"`` or ``"none"``.
    """

    executor: cf.Executor | None = None
    checkpoint: str | os.PathLike | None = None
    progress: bool | str | None = None
    callback: Callable[[Evaluation], None] | None = None
    ship_kernels: str = "auto"


@dataclass
class SearchResult:
    """What a stage-2 search found.

    Attributes:
        best: The best Solution (refined when ``refine=True``).
        alpha: Its α; branch: its branch; theta0: its θ(t₀) [rad].
        evaluations: Every evaluation, in the order they were asked for.
        best_evaluation: The best evaluation before refinement.
        method, solver: How the search ran.
        n_computed: Evaluations solved in this call; n_reused: taken from the checkpoint.
        complete: False when the search was interrupted; ``best`` is then the best so far.
        failures: Evaluations whose solve raised (not checkpointed: a rerun retries them).
        retried: Evaluations whose worker died and that were solved again in this process.
        manifold: The manifold searched.
        best_origin: How ``best`` was made: ``"evaluation"`` (the best evaluation as solved) or
            ``"refinement"`` (its pose refined).
        workers: Per worker (``host:pid``): its solves, how many ran on compiled kernels and how
            many interpreted, their seconds, and what happened to the kernels there
            (:func:`~redres.drivers.stage2.cluster.worker_summary`).
    """

    best: Solution
    alpha: np.ndarray
    branch: int
    theta0: np.ndarray
    evaluations: list[Evaluation]
    best_evaluation: Evaluation
    method: str
    solver: str
    n_computed: int
    n_reused: int
    complete: bool
    failures: list[Evaluation]
    retried: int
    manifold: SelfMotionManifold = field(repr=False)
    best_origin: str = "evaluation"
    workers: dict[str, dict] = field(default_factory=dict, repr=False)

    def __repr__(self) -> str:
        solved = sum(e.iterations > 0 for e in self.evaluations)
        return (
            f"SearchResult(method={self.method!r}, solver={self.solver!r}, Q*={float(self.best.cost):.8g}, "
            f"branch={self.branch}, alpha={np.round(self.alpha, 6).tolist()}, "
            f"evaluations={len(self.evaluations)} ({solved} solved, {self.n_reused} reused), "
            f"complete={self.complete}, failures={len(self.failures)})"
        )

    def summary(self) -> dict:
        """A JSON-able dict of the headline numbers."""
        return {
            "method": self.method,
            "solver": self.solver,
            "complete": self.complete,
            "evaluations": len(self.evaluations),
            "computed": self.n_computed,
            "reused": self.n_reused,
            "failures": len(self.failures),
            "retried": self.retried,
            "best_alpha": self.alpha.tolist(),
            "best_branch": self.branch,
            "best_theta0": self.theta0.tolist(),
            "best_cost_grid": self.best_evaluation.cost,
            "best_cost": float(self.best.cost),
            "best_origin": self.best_origin,
        }


def _options(method: Method, options, execution, flat: dict) -> tuple[SearchOptions, Execution, str]:
    """The two option objects from objects, dicts and flat keywords (flat keywords win), and the
    name the method's count was given by (for messages)."""

    def of(cls, value, what):
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            return _build(cls, dict(value), what)
        raise InvalidOptionError(
            f"{what} must be a {cls.__name__}, a dict or None, got {type(value).__name__}"
        )

    opts, exe = of(SearchOptions, options, "options"), of(Execution, execution, "execution")
    flat = dict(flat)
    given_as = method.counts
    renamed = {"seed": "rng", "budget": method.counts}  # the names of redres < 0.4
    old = {k: flat.pop(k) for k in list(flat) if k in renamed}
    flat |= _checks.renamed("search_initial_pose", old, renamed)
    if "budget" in old:
        given_as = "budget"
    names = {f.name for f in fields(SearchOptions)}, {f.name for f in fields(Execution)}
    unknown = sorted(set(flat) - names[0] - names[1])
    if unknown:
        raise InvalidOptionError(
            f"search_initial_pose has no option(s) {', '.join(map(repr, unknown))}; options: "
            f"{', '.join(sorted(names[0]))}; execution: {', '.join(sorted(names[1]))} (and budget, seed)"
        )
    opts = replace(opts, **{k: v for k, v in flat.items() if k in names[0]})
    exe = replace(exe, **{k: v for k, v in flat.items() if k in names[1]})
    return opts, exe, given_as


def _build(cls, values: dict, what: str):
    bad = sorted(set(values) - {f.name for f in fields(cls)})
    if bad:
        raise InvalidOptionError(f"{what} has no field(s) {', '.join(map(repr, bad))}")
    return cls(**values)


def _validate(
    problem: Problem, method: Method, opts: SearchOptions, exe: Execution, given_as: str
) -> SearchOptions:
    """Every option checked before any work; the count filled in once the manifold is known."""
    if not isinstance(problem, Problem):
        raise InvalidOptionError(f"problem must be a redres Problem, got {type(problem).__name__}")
    spec = get_solver(opts.solver)
    count = opts.count(method)
    if count is not None:
        count = _checks.integer(given_as, count, 2, InvalidOptionError)
        _check_evaluations(
            problem, method, count, 1, given_as=given_as
        )  # before any work (the manifold's branches >= 1)
    if exe.progress not in (True, False, None, "auto"):
        raise InvalidOptionError(f"progress must be True, False, None or 'auto', got {exe.progress!r}")
    _checks.integer("batch_size", opts.batch_size, 1, InvalidOptionError)
    if exe.executor is not None and not isinstance(exe.executor, cf.Executor):
        raise InvalidOptionError(
            f"executor must be a concurrent.futures.Executor, got {type(exe.executor).__name__}"
        )
    if exe.ship_kernels not in SHIP:
        raise InvalidOptionError(f"ship_kernels must be one of {', '.join(SHIP)}, got {exe.ship_kernels!r}")
    if not isinstance(opts.rng, int | np.integer | np.random.Generator) or isinstance(opts.rng, bool):
        raise InvalidOptionError(f"rng must be an int seed or a numpy Generator, got {opts.rng!r}")
    resolve_mode(opts.compiled)  # a bad value (or $REDRES_COMPILED) is refused before any work
    manifold = opts.manifold or SelfMotionManifold(problem)
    method.check(manifold, spec)
    if method.needs is not None:
        try:
            __import__(method.needs)
        except ImportError as e:
            raise MissingDependencyError(f"method={method.name!r}", method.needs, "search") from e
    count = method.default(manifold) if count is None else count
    return replace(opts, manifold=manifold, **{method.counts: count})


def search_initial_pose(
    problem: Problem,
    method: str = "grid",
    *,
    options: SearchOptions | Mapping[str, Any] | None = None,
    execution: Execution | Mapping[str, Any] | None = None,
    **keywords,
) -> SearchResult:
    """Find the initial pose θ(t₀) on Γ(x(t₀)) whose stage-1 optimum Q*_min is least.

    Args:
        problem: The problem; its θ(t₀) only fixes the task start and seeds the numeric manifold.
        method: A registered method (:mod:`redres.drivers.stage2.methods`): ``"grid"`` (the
            paper's conventional search), ``"ep"`` (evolutionary programming), ``"cma"``
            (CMA-ES, needs the ``cma`` package and n − m >= 2), ``"sweep"`` (n − m = 1: every
            branch walked with warm starts, then the best local minima refined) or
            ``"multistart"`` (free-initial-pose solves from poses spread over all of Γ; an
            evaluation's α is then the *index* of its start pose, branch 0, and its θ(t₀) the
            refined pose).
        options: :class:`SearchOptions` (or a dict of some): what the search computes.
        execution: :class:`Execution` (or a dict of some): where it runs.
        **keywords: Any field of either, flat (``solver="indirect"``, ``executor=pool``, ...);
            the deprecated ``budget`` sets the method's count (``grid_points``, ``evaluations``
            or ``starts``) and ``seed`` the ``rng``. A search of more than
            :data:`MAX_EVALUATIONS` solves is refused.

    Returns:
        A :class:`SearchResult`. Interrupted (Ctrl-C), it returns promptly the best so far,
        unrefined, with ``complete=False``: the solve that was running is dropped (never
        recorded), every finished evaluation is already in the checkpoint, and a rerun with the
        checkpoint solves exactly the evaluations that did not finish. In the main thread only
        the first Ctrl-C counts; more while the search wraps up are ignored.

    Raises:
        InvalidOptionError: An unknown method, solver or option, or a bad value (before any work).
        KeyboardInterrupt: Interrupted before any evaluation finished (nothing to return).
    """
    m = get_method(method)
    opts, exe, given_as = _options(m, options, execution, keywords)
    opts = _validate(problem, m, opts, exe, given_as)
    manifold, count = opts.manifold, opts.count(m)
    total = _check_evaluations(problem, m, count, len(manifold.branches), manifold.dim)
    seed = (
        int(opts.rng) if not isinstance(opts.rng, np.random.Generator) else int(opts.rng.integers(2**31 - 1))
    )
    skip = problem.has_state_penalty if opts.skip_infeasible is None else bool(opts.skip_infeasible)
    plan = m.plan(manifold, count, np.random.default_rng(seed), skip)
    store = Checkpoint(exe.checkpoint, search_fingerprint(problem, opts.solver, manifold, starts=plan))
    mode = resolve_mode(opts.compiled)
    spec = get_solver(opts.solver)
    if spec.accepts("compiled"):
        ensure_kernels(problem, mode, total)  # once, here: sent to the workers (or found in the cache)
    bar = _progress_bar(total, exe.progress, f"stage 2 ({method})")
    runner = Runner(
        problem, manifold, opts.solver, exe.executor, store, bar, exe.callback, skip,
        False if mode is False else None,
    )  # fmt: skip
    runner.batch_size, runner.seed = opts.batch_size, seed
    ship = exe.ship_kernels if spec.accepts("compiled") and mode is not False else "none"
    runner.dispatch = dispatch(exe.executor, problem, ship)
    complete = True
    with sigint_guard(first_only=True), warnings.catch_warnings():  # a repeated Ctrl-C waits for the wrap-up
        ignore_per_start_warnings()  # each start's outcome is in its Evaluation
        try:
            m.run(runner, manifold, count, np.random.default_rng(seed), plan)
        except (KeyboardInterrupt, SystemError) as err:  # a Ctrl-C can surface as a SystemError
            if not is_interrupt(err):
                raise
            complete = False
            warnings.warn(
                f"stage-2 search interrupted after {len(runner.evaluations)} evaluations; "
                "returning the best so far (unrefined)",
                stacklevel=2,
            )
        finally:
            if bar is not None:
                bar.close()
        result = _result(problem, runner, method, complete, opts.refine and m.refines == "best")
        if m.refines == "minima" and opts.refine and result.complete:
            result = _refine_minima(runner, result, SWEEP_REFINE)
        return result


def _check_evaluations(
    problem: Problem, method: Method, count: int, branches: int, dim: int | None = None, given_as: str = ""
) -> int:
    """The number of stage-1 solves of a search, or InvalidOptionError above MAX_EVALUATIONS
    (naming the count as the caller gave it, ``given_as``)."""
    name = given_as or method.counts
    d = problem.n - problem.m if dim is None else dim
    total = method.solves(count, branches, d)
    if total <= MAX_EVALUATIONS:
        return total
    each = problem.resource_estimate()["solve_time"]
    gridded = method.counts == "grid_points"
    what = f"{branches} branch(es) × {count}^{d} = {total:,}" if gridded else f"{total:,}"
    if gridded:
        b = int((MAX_EVALUATIONS / branches) ** (1 / d)) + 1
        while branches * b**d > MAX_EVALUATIONS:
            b -= 1
        fix = f"use {name} <= {b} for n − m = {d}, or method='ep'/'cma' with a number of evaluations"
    else:
        fix = f"use {name} <= {MAX_EVALUATIONS:,}"
    raise InvalidOptionError(
        f"a {method.name} search with {name}={count} asks for {what} stage-1 solves (about "
        f"{duration(total * each)} at an estimated {each:.2g} s each), more than MAX_EVALUATIONS = "
        f"{MAX_EVALUATIONS:,}; {fix}"
    )


def _progress_bar(total, progress, desc):
    if progress is None or progress == "auto":
        isatty = getattr(sys.stderr, "isatty", None)
        progress = bool(isatty and isatty())
    if not progress:
        return None
    try:
        from tqdm.auto import tqdm  # optional dependency
    except ImportError:
        return None
    return tqdm(total=total, desc=desc, unit="solve")


def search_fingerprint(problem: Problem, solver: str, manifold: SelfMotionManifold, *, starts=None) -> str:
    """What a checkpoint's evaluations depend on: the problem, the stage-1 solver, the manifold.

    The manifold's part is its kind, the task's start point and its coordinates: the chart
    (reference pose and basis) for n − m >= 2, the traced components for the numeric n − m = 1,
    so that an α is only ever reused for the pose it meant. A multistart's α is an index into its
    spread set of start poses, ``starts`` (K, n), so that set is part of its fingerprint.
    """
    chart = (
        [manifold.reference, manifold.chart]
        if manifold.chart is not None
        else [c.poses for c in manifold.components]
    )
    limits = {name: get_solver(name).search_max_iter for name in ("direct", "indirect")}
    return function_hash(
        problem.fingerprint(),
        solver,
        json.dumps(limits, sort_keys=True),
        manifold.kind,
        np.asarray(manifold.x0),
        *[np.asarray(a, float) for a in chart],
        *(
            ()
            if starts is None
            else ("multistart", multistart.MULTISTART_MAX_ITER, np.asarray(starts, float))
        ),
    )


def _refine_minima(runner: Runner, result: SearchResult, count: int) -> SearchResult:
    """Refine the ``count`` best local minima of a sweep (in parallel) and keep the best.

    Only minima within :data:`SWEEP_REFINE_WITHIN` of the best cost are refined: a basin that
    much worse is not won back by moving the pose within it. A refinement replaces ``best`` when
    it converged, costs no more and succeeds (or ``best`` did not succeed either). Interrupted,
    it returns ``result`` unrefined with ``complete=False``.
    """
    minima = local_minima(result.evaluations)
    limit = (1 + SWEEP_REFINE_WITHIN) * min((e.cost for e in minima), default=np.inf)
    picks = [e for e in minima if e.cost <= limit][:count]
    if not picks:
        return result
    try:
        found = refine(runner, picks)
    except KeyboardInterrupt:
        warnings.warn("stage-2 refinement interrupted; returning the best evaluation unrefined", stacklevel=3)
        return replace(result, complete=False)
    # never trade a successful best for a refinement that is not (e.g. a rate limit exceeded)
    best_ok = result.best.success
    better = [s for s in found if s.converged and s.cost <= result.best.cost and (s.success or not best_ok)]
    if not better:
        return result
    best = min(better, key=lambda s: s.cost)
    alpha, branch = result.manifold.coordinates(best.theta[0])
    return replace(
        result, best=best, alpha=alpha, branch=branch, theta0=best.theta[0].copy(), best_origin="refinement"
    )


def _result(problem: Problem, runner: Runner, method: str, complete: bool, refine_best: bool) -> SearchResult:
    """The result: the best evaluation (converged first, then by cost), refined when asked."""
    done = [e for e in runner.evaluations if np.isfinite(e.cost)]
    if not done and not complete:
        raise KeyboardInterrupt  # interrupted before anything finished: nothing to return
    if not done:
        raise SearchError(
            f"stage 2 found no initial pose it could solve from ({len(runner.evaluations)} evaluations: "
            f"{', '.join(sorted({e.status for e in runner.evaluations})) or 'none'})"
        )
    best_e = min(done, key=lambda e: (not e.converged, e.cost))
    best = guess = solution_of(problem, best_e, runner.solver, "best evaluation of the search")
    origin = "evaluation"
    if refine_best and complete:  # no refinement after an interrupt: return promptly
        try:
            found = refine(runner, [best_e], max_iter=None)
        except (KeyboardInterrupt, SystemError) as err:
            if not is_interrupt(err):
                raise
            complete, found = False, []
            warnings.warn(
                "stage-2 refinement interrupted; returning the best evaluation unrefined", stacklevel=3
            )
        if found and found[0].converged and found[0].cost <= guess.cost:
            best, origin = found[0], "refinement"
    alpha, branch = runner.manifold.coordinates(best.theta[0])
    return SearchResult(
        best=best,
        alpha=alpha,
        branch=branch,
        theta0=best.theta[0].copy(),
        evaluations=list(runner.evaluations),
        best_evaluation=best_e,
        method=method,
        solver=runner.solver,
        n_computed=runner.n_computed,
        n_reused=runner.n_reused,
        complete=complete,
        failures=list(runner.failures),
        retried=runner.retried,
        manifold=runner.manifold,
        best_origin=origin,
        workers=worker_summary(runner.evaluations, runner.worker_events),
    )


METHODS = method_names()
