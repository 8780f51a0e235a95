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
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from ... import _checks
from ..._casadi import function_hash
from ..._format import duration
from ..._interrupts import is_interrupt, sigint_guard
from ..._io import jsonable
from ..._quiet import quiet_solves
from ...exceptions import InvalidOptionError, MissingDependencyError
from ...model.problem import Problem
from ...solvers import kernels
from ...solvers.registry import DEFAULT_SOLVER, get_solver, search_caps
from .auto import choose_method
from .checkpoint import Checkpoint, Evaluation
from .cluster import SHIP, dispatch
from .manifold import SelfMotionManifold
from .methods import BUILTIN_COUNTS, Method, count_names, get_method
from .resolution import warn_if_sparse
from .result import SearchResult, answer
from .runner import Runner, ignore_per_start_warnings

__all__ = [
    "MAX_EVALUATIONS",
    "Execution",
    "SearchOptions",
    "option_names",
    "search_fingerprint",
    "search_initial_pose",
]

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
        counts: The counts of methods sized by a name of their own (``{name: count}``; flat
            keywords of :func:`~redres.search_initial_pose` by that name land here).
        rng: Random state of EP, CMA-ES and the multistart's spread set: an int seed or a
            ``numpy.random.Generator``; the search is deterministic for an int.
        solver: The registered stage-1 solver (:mod:`redres.solvers`), by default
            :data:`~redres.solvers.registry.DEFAULT_SOLVER`; the search asks its spec what it can
            do (a free initial pose, compiled kernels, its iteration cap).
        solver_options: Options of every stage-1 solve (e.g. ``{"backend": "fatrop"}``), checked
            against the solver's before any work; part of the checkpoint's fingerprint.
        refine: Refine the best as the method says (its
            :attr:`~redres.drivers.stage2.methods.Method.refinement`: by default the best pose by
            the free-initial-pose solve or descent along Γ; a sweep its best local minima).
        skip_infeasible: Do not solve from poses outside the joint limits or inside an obstacle
            (recorded with status ``infeasible start``; EP re-draws them). Default: True when
            the problem penalizes the state constraints. Such starts cost 1e3–1e10 on the
            paper's example and most hit IPOPT's iteration limit.
        compiled: With a solver that runs on compiled kernels (``SolverSpec.compiled_kernels``),
            compile the problem's interval kernels before the search: None (default) when their
            estimated saving exceeds the compile (:func:`redres.solvers.kernels.compile_pays_off`),
            True always when not cached, False (or ``$REDRES_COMPILED=0``) never, every solve
            interpreted.
        manifold: The :class:`~redres.SelfMotionManifold` to search; default
            ``SelfMotionManifold(problem)``.
        batch_size: Evaluations per batch of the grid (warm starts come from earlier batches).
        finish: Make the best candidates feasible when they are not (:func:`solve_feasible
            <redres.solve_feasible>`: continuation, then hard constraints) and rank again, so
            that the answer is the best motion that keeps every limit
            (:mod:`redres.drivers.stage2.result`).
    """

    grid_points: int | None = None
    evaluations: int | None = None
    starts: int | None = None
    counts: Mapping[str, int] | None = None
    rng: int | np.random.Generator = 0
    solver: str = DEFAULT_SOLVER
    solver_options: Mapping[str, Any] | None = None
    refine: bool = True
    skip_infeasible: bool | None = None
    compiled: bool | None = None
    manifold: SelfMotionManifold | None = None
    batch_size: int = 8
    finish: bool = True

    def count(self, method: Method) -> int | None:
        """The number the method counts (its :attr:`~redres.drivers.stage2.methods.Method.counts`),
        if given."""
        return self.count_of(method.counts)

    def count_of(self, name: str) -> int | None:
        """The count ``name`` (``grid_points``, ``evaluations``, ``starts`` or a method's own), if
        given."""
        if name in BUILTIN_COUNTS:
            return getattr(self, name)
        return dict(self.counts or {}).get(name)

    def with_count(self, name: str, value: int) -> SearchOptions:
        """These options with the count ``name`` set to ``value``."""
        if name in BUILTIN_COUNTS:
            return replace(self, **{name: value})  # type: ignore[arg-type]  # a count field, by name
        return replace(self, counts=dict(self.counts or {}) | {name: value})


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


def _options(options, execution, flat: dict) -> tuple[SearchOptions, Execution, Any]:
    """The two option objects from objects, dicts and flat keywords (flat keywords win), and the
    deprecated ``budget`` (the method's count, mapped once the method is known) or None."""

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
    renamed = {"seed": "rng"}  # the names of redres < 0.4
    old = {k: flat.pop(k) for k in list(flat) if k in renamed}
    flat |= _checks.renamed("search_initial_pose", old, renamed)
    budget = flat.pop("budget", None)
    if budget is not None:
        warnings.warn(
            "search_initial_pose: budget= is deprecated; give the method's own count "
            "(grid_points, evaluations or starts)",
            DeprecationWarning,
            stacklevel=3,
        )
    names = {f.name for f in fields(SearchOptions)}, {f.name for f in fields(Execution)}
    own = set(count_names()) - names[0]  # the counts of methods sized by a name of their own
    unknown = sorted(set(flat) - names[0] - names[1] - own)
    if unknown:
        raise InvalidOptionError(
            f"search_initial_pose has no option(s) {', '.join(map(repr, unknown))}; options: "
            f"{', '.join(sorted(names[0] | own))}; execution: {', '.join(sorted(names[1]))} "
            "(and budget, seed)"
        )
    opts = replace(opts, **{k: v for k, v in flat.items() if k in names[0]})
    for k in sorted(own & set(flat)):
        opts = opts.with_count(k, flat[k])
    exe = replace(exe, **{k: v for k, v in flat.items() if k in names[1]})
    return opts, exe, budget


def option_names() -> tuple[str, ...]:
    """Every keyword of :func:`search_initial_pose`: the fields of :class:`SearchOptions` and
    :class:`Execution`, and the counts of the registered methods."""
    names = {f.name for f in fields(SearchOptions)} | {f.name for f in fields(Execution)}
    return tuple(sorted(names | set(count_names())))


def _build(cls, values: dict, what: str):
    bad = sorted(set(values) - {f.name for f in fields(cls)})
    if bad:
        raise InvalidOptionError(f"{what} has no field(s) {', '.join(map(repr, bad))}")
    return cls(**values)


def _check_execution(opts: SearchOptions, exe: Execution) -> None:
    """The options that do not depend on the method, checked."""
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
    kernels.resolve_mode(opts.compiled)  # a bad value (or $REDRES_COMPILED) is refused before any work
    if opts.solver_options is not None and not isinstance(opts.solver_options, Mapping):
        raise InvalidOptionError(
            f"solver_options must be a dict of the solver's options, got {type(opts.solver_options).__name__}"
        )


def _prepare(problem, method: str, options, execution, keywords) -> tuple[Method, SearchOptions, Execution]:
    """Every option checked before any work (the manifold built, ``auto`` resolved, the count set)."""
    if not isinstance(problem, Problem):
        raise InvalidOptionError(f"problem must be a redres Problem, got {type(problem).__name__}")
    if method != "auto":
        get_method(method)  # an unknown method is refused first
    opts, exe, budget = _options(options, execution, keywords)
    spec = get_solver(opts.solver)
    _check_execution(opts, exe)
    spec.check_options(_solve_options(spec, opts), "search_initial_pose")
    given = {k: opts.count_of(k) for k in count_names()}
    for name, count in [*given.items(), ("budget", budget)]:
        if count is not None:
            _checks.integer(name, count, 2, InvalidOptionError)
    if method != "auto":  # the count against the limit before the manifold is built
        m = get_method(method)
        count = budget if budget is not None else given[m.counts]
        if count is not None:
            _check_evaluations(problem, m, count, 1, given_as="budget" if budget is not None else m.counts)
    kernels.restore_model(problem, opts.compiled)  # a cached entry's model, before the manifold builds one
    manifold = opts.manifold or SelfMotionManifold(problem)
    m = get_method(choose_method(manifold, spec.free_initial_pose) if method == "auto" else method)
    if manifold.dim == 0 and m.name != "grid":
        raise InvalidOptionError(
            f"nothing to search: every self-motion of this task moves only joints {list(manifold.idle)}, "
            "which move no task point; use method='grid' or 'auto' (one pose)"
        )
    m.check(manifold, spec)
    if m.needs is not None:
        try:
            __import__(m.needs)
        except ImportError as e:
            raise MissingDependencyError(f"method={m.name!r}", m.needs, "search") from e
    count = budget if budget is not None else given[m.counts]
    count = m.default(manifold) if count is None else count
    return m, replace(opts, manifold=manifold).with_count(m.counts, count), exe


def _solve_options(spec, opts: SearchOptions) -> dict:
    """What every stage-1 solve of the search gets besides its pose, guess and cap: the
    ``solver_options``, and ``compiled`` for a solver that runs on compiled kernels."""
    out = dict(opts.solver_options or {})
    if spec.compiled_kernels:
        out["compiled"] = False if kernels.resolve_mode(opts.compiled) is False else None
    return out


def search_initial_pose(
    problem: Problem,
    method: str = "auto",
    *,
    options: SearchOptions | Mapping[str, Any] | None = None,
    execution: Execution | Mapping[str, Any] | None = None,
    **keywords,
) -> SearchResult:
    """Find the initial pose θ(t₀) on Γ(x(t₀)) whose stage-1 optimum Q*_min is least.

    Args:
        problem: The problem; its θ(t₀) only fixes the task start and seeds the numeric manifold.
        method: ``"auto"`` (the default: the method the manifold calls for,
            :mod:`redres.drivers.stage2.auto`) or a registered method
            (:mod:`redres.drivers.stage2.methods`): ``"grid"`` (the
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
        A :class:`SearchResult`: ``best`` is the best motion that keeps every limit (ranked by
        the verdict, the best candidates made feasible: :mod:`redres.drivers.stage2.result`),
        ``penalized`` the penalized optimum. Interrupted (Ctrl-C), it returns promptly the best so far,
        unrefined, with ``complete=False``: the solve that was running is dropped (never
        recorded), every finished evaluation is already in the checkpoint, and a rerun with the
        checkpoint solves exactly the evaluations that did not finish. In the main thread only
        the first Ctrl-C counts; more while the search wraps up are ignored.

    Raises:
        InvalidOptionError: An unknown method, solver or option, or a bad value (before any work).
        KeyboardInterrupt: Interrupted before any evaluation finished (nothing to return).
    """
    m, opts, exe = _prepare(problem, method, options, execution, keywords)
    manifold, count = opts.manifold, opts.count(m)
    if manifold is None or count is None:
        raise RuntimeError("the search options were prepared without a manifold or a count")
    total = _check_evaluations(problem, m, count, len(manifold.branches), manifold.dim)
    _warn_if_long(problem, m, total)
    seed = (
        int(opts.rng) if not isinstance(opts.rng, np.random.Generator) else int(opts.rng.integers(2**31 - 1))
    )
    skip = problem.has_state_penalty if opts.skip_infeasible is None else bool(opts.skip_infeasible)
    plan = m.plan(manifold, count, np.random.default_rng(seed), skip)
    fingerprint = search_fingerprint(
        problem, opts.solver, manifold, method=m, plan=plan, solver_options=opts.solver_options
    )
    store = Checkpoint(exe.checkpoint, fingerprint, problem)
    mode = kernels.resolve_mode(opts.compiled)
    spec = get_solver(opts.solver)
    kernel_problem = spec.kernels_of(problem, opts.solver_options or {})  # a screened solve's: no pairs
    if spec.compiled_kernels and kernels.serve(kernel_problem):
        # once, here: sent to the workers (or found in the cache)
        kernels.ensure_kernels(kernel_problem, mode, total)
    bar = _progress_bar(total, exe.progress, f"stage 2 ({m.name})")
    runner = Runner(
        problem, manifold, opts.solver, exe.executor, store, bar, exe.callback, skip,
        batch_size=opts.batch_size, seed=seed, options=_solve_options(spec, opts),
    )  # fmt: skip
    ship = exe.ship_kernels if spec.compiled_kernels and mode is not False else "none"
    runner.dispatch = dispatch(exe.executor, problem, ship, kernel_problem)
    complete = True
    # a repeated Ctrl-C waits for the wrap-up; the solves keep their progress lines to themselves
    with sigint_guard(first_only=True), warnings.catch_warnings(), quiet_solves():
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
                if complete:  # a method may stop before its planned count (a sweep's walk ends)
                    bar.total = bar.n
                bar.close()
        result = answer(runner, m, count, complete, refine=bool(opts.refine), finish=opts.finish)
    warn_if_sparse(result.resolution, m.name, m.counts, stacklevel=2)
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


#: A search estimated to take longer than this [s] says so before it starts.
LONG_SEARCH = 180.0


def _warn_if_long(problem: Problem, method: Method, total: int) -> None:
    """Warn with the estimate when ``total`` solves are estimated above :data:`LONG_SEARCH`."""
    each = problem.resource_estimate()["solve_time"]
    if total * each > LONG_SEARCH:
        warnings.warn(
            f"stage 2 ({method.name}) asks for {total:,} stage-1 solves, estimated {duration(total * each)} "
            f"at {each:.2g} s each (interpreted; the compiled kernels are several times faster); "
            "interrupt with Ctrl-C to keep the best so far, or ask for fewer",
            UserWarning,
            stacklevel=3,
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


def search_fingerprint(
    problem: Problem,
    solver: str,
    manifold: SelfMotionManifold,
    *,
    method: Method | str | None = None,
    plan=None,
    solver_options: Mapping[str, Any] | None = None,
    starts=None,
) -> str:
    """What a checkpoint's evaluations depend on: the problem, the stage-1 solver (its name, its
    search iteration cap, :func:`~redres.solvers.registry.search_caps`, and the ``solver_options``
    when given), the manifold, and what the method planned.

    The manifold's part is its kind, the task's start point and its coordinates: the chart
    (reference pose and basis) for n − m >= 2, the traced components for the numeric n − m = 1,
    so that an α is only ever reused for the pose it meant. The method's part is its
    :attr:`~redres.drivers.stage2.methods.Method.fingerprint` of its ``plan`` (a multistart's α
    is an index into its spread set of start poses, so that set is part of it); ``starts=`` is
    the multistart's plan, as 0.4 took it.
    """
    if starts is not None:
        method, plan = "multistart", starts
    m = get_method(method) if isinstance(method, str) else method
    planned = () if m is None or plan is None else m.fingerprint(plan)
    chart = (
        [manifold.reference, manifold.chart]
        if manifold.chart is not None
        else [c.poses for c in manifold.components]
    )
    return function_hash(
        problem.fingerprint(),
        solver,
        json.dumps(search_caps(solver), sort_keys=True),
        manifold.kind,
        np.asarray(manifold.x0),
        *[np.asarray(a, float) for a in chart],
        *planned,
        *(() if not solver_options else (json.dumps(jsonable(dict(solver_options)), sort_keys=True),)),
    )
