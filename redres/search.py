r"""Stage 2 (Section 4.2): the initial pose of globally least cost on the self-motion manifold.

Q*_min(α) is the stage-1 optimum from θ(t₀) = θ(α). :func:`search_initial_pose` evaluates it
over Γ(x(t₀)) by the paper's grid search, by evolutionary programming (EP, as the paper
suggests) or by CMA-ES, then refines the best pose locally. Two methods are made for 7-dof
arms: ``"sweep"`` (n − m = 1) walks every component of Γ with warm starts along each curve and
refines the best few local minima; ``"multistart"`` (any n − m, meant for n − m >= 2) solves the
free-initial-pose problem from poses spread over all of Γ, not one chart.

The runner (warm starts, executors, retries) is in ``redres._runner``, the checkpoint file
(one JSON line per finished evaluation, reused by a rerun) in ``redres._checkpoint``.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import os
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import _checks
from ._checkpoint import Checkpoint, Evaluation, evaluation_key
from ._runner import SEARCH_MAX_ITER, Runner, ignore_per_start_warnings, worker_problem
from ._solver_call import is_interrupt, sigint_guard
from .exceptions import InvalidOptionError, MissingDependencyError, PoseError, SearchError
from .kernel_cache import compile_kernels, compile_pays_off, resolve_mode
from .kinematics import function_hash
from .manifold import SelfMotionManifold
from .problem import Problem, _duration
from .solution import Solution

__all__ = ["METHODS", "Evaluation", "SearchResult", "search_initial_pose"]

METHODS = ("grid", "ep", "cma", "sweep", "multistart")
SOLVERS = ("direct", "indirect")
#: Default grid points per branch (n − m = 1; 6 per dimension for n − m >= 2).
DEFAULT_GRID = 72
#: Default number of stage-1 solves of EP and CMA-ES.
DEFAULT_BUDGET = 48
#: Default number of stage-1 solves of a sweep (spread over the feasible length of every component).
DEFAULT_SWEEP = 16
#: Default number of start poses (free-initial-pose solves) of a multistart.
DEFAULT_STARTS = 24
#: Iteration limit of each free-initial-pose solve of a multistart: on panda_problem() (24 spread
#: starts) those that converged took 7–86 IPOPT iterations; the three that failed ran into any limit.
MULTISTART_MAX_ITER = 100
#: Local minima of a sweep refined by the free-initial-pose solve (in parallel on the executor):
#: at most this many, and only those within this relative margin of the best cost.
SWEEP_REFINE = 3
SWEEP_REFINE_WITHIN = 0.1
#: Most stage-1 solves a search may ask for (grid: branches × budget^(n − m)); a larger search
#: is refused before any work, with the count and a time estimate in the message.
MAX_EVALUATIONS = 100_000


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
        }


def search_initial_pose(
    problem: Problem,
    method: str = "grid",
    *,
    budget: int | None = None,
    seed: int = 0,
    solver: str = "direct",
    executor: cf.Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
    progress: bool | None = None,
    refine: bool = True,
    manifold: SelfMotionManifold | None = None,
    batch_size: int = 8,
    callback: Callable[[Evaluation], None] | None = None,
    skip_infeasible: bool | None = None,
    compiled: bool | None = None,
) -> SearchResult:
    """Find the initial pose θ(t₀) on Γ(x(t₀)) whose stage-1 optimum Q*_min is least.

    Args:
        problem: The problem; its θ(t₀) only fixes the task start and seeds the numeric manifold.
        method: ``"grid"`` (the paper's conventional search), ``"ep"`` (evolutionary
            programming, Fogel style), ``"cma"`` (CMA-ES, needs the ``cma`` package and n − m >= 2),
            ``"sweep"`` (n − m = 1: every branch walked with warm starts along the curve, the
            budget split by feasible length, then the :data:`SWEEP_REFINE` best local minima
            refined; see :func:`_sweep`) or ``"multistart"`` (direct solver only: ``budget``
            poses spread over all of Γ by :meth:`SelfMotionManifold.spread`, each solved with
            the free-initial-pose refinement, the best kept; an evaluation's α is then the
            *index* of its start pose in that set, branch 0, and its θ(t₀) the refined pose).
        budget: Grid: points per branch, default 72 (per dimension for n − m >= 2, default 6).
            EP and CMA: number of stage-1 solves, default 48. Sweep: about this many stage-1
            solves, default 16. Multistart: start poses (one free-pose solve each), default 24.
            A search of more than :data:`MAX_EVALUATIONS` solves (grid: branches × budget^(n − m))
            is refused.
        seed: Random seed (EP, CMA); the search is deterministic for a given seed.
        solver: ``"direct"`` (IPOPT) or ``"indirect"`` (L-BFGS on the discrete adjoint).
        executor: A ``concurrent.futures.Executor`` (``ProcessPoolExecutor``, dask's
            ``Client.get_executor()``) to run the solves; None runs them here.
        checkpoint: A JSON-lines file; finished evaluations are appended as they finish and
            reused on a rerun.
        progress: Show a progress bar (tqdm, when installed): True always, False never, None
            (or ``"auto"``, the default) only when standard error is a terminal.
        refine: Polish the best pose: ``solve_direct(free_initial_pose=True)`` (direct) or
            projected costate-gradient steps along Γ (indirect).
        manifold: The manifold to search; default ``SelfMotionManifold(problem)``.
        batch_size: Evaluations per batch of the grid (warm starts come from earlier batches).
        callback: Called with each finished :class:`Evaluation`.
        skip_infeasible: Do not solve from poses outside the joint limits or inside an obstacle
            (recorded with status ``infeasible start``; EP re-draws them). Default: True when
            the problem penalizes the state constraints. Such starts cost 1e3–1e10 on the
            paper's example and most hit IPOPT's iteration limit.
        compiled: With the direct solver, compile the problem's interval kernels before the
            search (:func:`~redres.compile_kernels`, once per problem fingerprint: seconds for
            the paper's example, 10–20 s for a 7-dof arm; every later solve, in any worker that
            sees the cache, is then several times faster). ``None`` (default): compile when they
            are not cached and the search's solves are estimated to cost more than compiling
            (:func:`redres.kernel_cache.compile_pays_off`), and use them when cached; ``True``:
            compile when not cached; ``False`` (or ``$REDRES_COMPILED=0``): compile nothing and
            solve interpreted. Without a C compiler the search runs interpreted, with a
            one-line note.

    Returns:
        A :class:`SearchResult`. Interrupted (Ctrl-C), it returns promptly the best so far,
        unrefined, with ``complete=False``: the solve that was running is dropped (never
        recorded), every finished evaluation is already in the checkpoint, and a rerun with the
        checkpoint solves exactly the evaluations that did not finish. In the main thread only
        the first Ctrl-C counts; more while the search wraps up are ignored.

    Raises:
        KeyboardInterrupt: Interrupted before any evaluation finished (nothing to return).
    """
    _checks.choice("method", method, METHODS, InvalidOptionError)
    _checks.choice("solver", solver, SOLVERS, InvalidOptionError)
    if not isinstance(problem, Problem):
        raise InvalidOptionError(f"problem must be a redres Problem, got {type(problem).__name__}")
    if budget is not None:
        budget = _checks.integer("budget", budget, 2, InvalidOptionError)
        _check_evaluations(problem, method, budget, 1)  # before any work (the manifold's branches >= 1)
    if progress not in (True, False, None, "auto"):
        raise InvalidOptionError(f"progress must be True, False, None or 'auto', got {progress!r}")
    batch_size = _checks.integer("batch_size", batch_size, 1, InvalidOptionError)
    if executor is not None and not isinstance(executor, cf.Executor):
        raise InvalidOptionError(
            f"executor must be a concurrent.futures.Executor, got {type(executor).__name__}"
        )
    mode = resolve_mode(compiled)  # a bad value (or $REDRES_COMPILED) is refused before any work
    manifold = manifold or SelfMotionManifold(problem)
    if method == "cma" and manifold.dim < 2:
        raise InvalidOptionError(
            "method='cma' needs n - m >= 2 (CMA-ES is not defined in one dimension); use 'ep' or 'grid'"
        )
    if method == "cma":
        try:
            import cma  # noqa: F401
        except ImportError as e:
            raise MissingDependencyError("method='cma'", "cma", "search") from e
    if method == "sweep" and manifold.dim != 1:
        raise InvalidOptionError(
            f"method='sweep' walks the curves of a one-dimensional manifold (n - m = 1); this one has "
            f"n - m = {manifold.dim}: use 'multistart', 'cma', 'ep' or 'grid'"
        )
    if method == "multistart" and solver != "direct":
        raise InvalidOptionError(
            "method='multistart' refines every start with the free-initial-pose direct solve; "
            "use solver='direct'"
        )
    if budget is None:
        budget = {"sweep": DEFAULT_SWEEP, "multistart": DEFAULT_STARTS}.get(
            method, DEFAULT_BUDGET if method != "grid" else (DEFAULT_GRID if manifold.dim == 1 else 6)
        )
    total = _check_evaluations(problem, method, budget, len(manifold.branches), manifold.dim)
    starts = None
    if method == "multistart":  # the spread set is part of what an evaluation means
        skip = problem.has_state_penalty if skip_infeasible is None else bool(skip_infeasible)
        starts = manifold.spread(budget, seed=seed, feasible_only=skip)
    store = Checkpoint(checkpoint, search_fingerprint(problem, solver, manifold, starts=starts))
    if solver == "direct" and (mode is True or (mode is None and compile_pays_off(problem, total))):
        compile_kernels(problem)  # once, here: the workers find it in the cache
    bar = _progress_bar(total, progress, f"stage 2 ({method})")
    if skip_infeasible is None:
        skip_infeasible = problem.has_state_penalty
    runner = Runner(
        problem,
        manifold,
        solver,
        executor,
        store,
        bar,
        callback,
        bool(skip_infeasible),
        False if mode is False else None,
    )
    complete = True
    with sigint_guard(first_only=True), warnings.catch_warnings():  # a repeated Ctrl-C waits for the wrap-up
        ignore_per_start_warnings()  # each start's outcome is in its Evaluation
        try:
            if method == "grid":
                cands = manifold.grid(budget)
                for k in range(0, len(cands), batch_size):
                    runner.run(cands[k : k + batch_size])
            elif method == "ep":
                _ep(runner, manifold, budget, np.random.default_rng(seed))
            elif method == "sweep":
                _sweep(runner, manifold, budget)
            elif method == "multistart":
                _multistart(runner, starts)
            else:
                _cma(runner, manifold, budget, seed)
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
        own = method in ("sweep", "multistart")  # they refine (or are refined) their own way
        result = _result(problem, runner, manifold, method, solver, complete, refine and not own)
        if method == "sweep" and refine and result.complete:
            result = _refine_few(problem, runner, result, SWEEP_REFINE)
        return result


def _check_evaluations(
    problem: Problem, method: str, budget: int, branches: int, dim: int | None = None
) -> int:
    """The number of stage-1 solves of a search, or InvalidOptionError above MAX_EVALUATIONS."""
    d = problem.n - problem.m if dim is None else dim
    total = branches * budget**d if method == "grid" else budget
    if total <= MAX_EVALUATIONS:
        return total
    each = problem.resource_estimate()["solve_time"]
    what = f"{branches} branch(es) × {budget}^{d} = {total:,}" if method == "grid" else f"{total:,}"
    if method == "grid":
        b = int((MAX_EVALUATIONS / branches) ** (1 / d)) + 1
        while branches * b**d > MAX_EVALUATIONS:
            b -= 1
        fix = f"use budget <= {b} for n − m = {d}, or method='ep'/'cma' with a budget of solves"
    else:
        fix = f"use budget <= {MAX_EVALUATIONS:,}"
    raise InvalidOptionError(
        f"a {method} search with budget={budget} asks for {what} stage-1 solves (about "
        f"{_duration(total * each)} at an estimated {each:.2g} s each), more than MAX_EVALUATIONS = "
        f"{MAX_EVALUATIONS:,}; {fix}"
    )


def _progress_bar(total, progress, desc):
    if progress is None or progress == "auto":
        isatty = getattr(sys.stderr, "isatty", None)
        progress = bool(isatty and isatty())
    if not progress:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=desc, unit="solve")


def search_fingerprint(
    problem: Problem, solver: str, manifold: SelfMotionManifold, *, starts: np.ndarray | None = None
) -> str:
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
    return function_hash(
        problem.fingerprint(),
        solver,
        json.dumps(SEARCH_MAX_ITER, sort_keys=True),
        manifold.kind,
        np.asarray(manifold.x0),
        *[np.asarray(a, float) for a in chart],
        *(() if starts is None else ("multistart", MULTISTART_MAX_ITER, np.asarray(starts, float))),
    )


def _ep(runner: Runner, manifold: SelfMotionManifold, budget: int, rng: np.random.Generator) -> None:
    """Fogel's evolutionary programming over (α, branch).

    μ parents each make one child: σ' = σ·exp(τ·N(0,1)), α' = α + σ'·N(0, I); the branch flips
    with probability 0.15. Survivors by stochastic tournament: every one of the 2μ individuals
    meets q = 5 random opponents and scores a win for each it is no worse than; the μ highest
    scores survive. Unreachable (and, with ``skip_infeasible``, infeasible) α are re-drawn and do not count
    against the budget.
    """
    d, branches = manifold.dim, manifold.branches
    mu = max(2, min(8, budget // 4))
    tau = 1.0 / np.sqrt(2.0 * np.sqrt(d))

    def draw_reachable(propose):
        for _ in range(200):
            a, b = propose()
            try:
                th = manifold.theta(a, b)
            except PoseError:
                continue
            if not runner.skip_infeasible or manifold.feasible(th):
                return a, b
        return propose()

    def uniform():
        b = branches[rng.integers(len(branches))]
        lo, hi = manifold.alpha_range(b)
        return rng.uniform(lo, hi, d), b

    parents = []
    for _ in range(mu):
        a, b = draw_reachable(uniform)
        lo, hi = manifold.alpha_range(b)
        parents.append([a, b, np.full(d, (hi - lo) / 6.0)])
    costs = [e.cost for e in runner.run([(p[0], p[1]) for p in parents])]
    used = mu
    while used + mu <= budget:
        children = []
        for a, b, s in parents:

            def mutate(a=a, b=b, s=s):
                s2 = s * np.exp(tau * rng.standard_normal(d))
                b2 = branches[rng.integers(len(branches))] if rng.random() < 0.15 else b
                lo, hi = manifold.alpha_range(b2)
                a2 = a + s2 * rng.standard_normal(d)
                if d == 1:
                    a2 = lo + (a2 - lo) % (hi - lo)
                mutate.sigma = s2
                return a2, b2

            a2, b2 = draw_reachable(mutate)
            children.append([a2, b2, mutate.sigma])
        ccosts = [e.cost for e in runner.run([(c[0], c[1]) for c in children])]
        used += mu
        pool, pcost = parents + children, np.array(costs + ccosts)
        wins = np.array(
            [np.sum(pcost[i] <= pcost[rng.integers(len(pool), size=5)]) for i in range(len(pool))]
        )
        order = np.lexsort((pcost, -wins))[:mu]
        parents = [pool[i] for i in order]
        costs = [float(pcost[i]) for i in order]


def _cma(runner: Runner, manifold: SelfMotionManifold, budget: int, seed: int) -> None:
    """CMA-ES (the ``cma`` package) over α on branch 0 of the manifold's chart."""
    import cma

    lo, hi = manifold.alpha_range(manifold.branches[0])
    es = cma.CMAEvolutionStrategy(
        np.zeros(manifold.dim),
        (hi - lo) / 8.0,
        {"seed": seed + 1, "maxfevals": budget, "verbose": -9, "bounds": [lo, hi]},
    )
    used = 0
    while not es.stop() and used < budget:
        xs = es.ask()[: budget - used]
        evs = runner.run([(np.asarray(x), manifold.branches[0]) for x in xs])
        used += len(xs)
        if len(xs) < es.popsize:
            break
        es.tell(xs, [e.cost if np.isfinite(e.cost) else 1e30 for e in evs])


def _sweep(runner: Runner, manifold: SelfMotionManifold, budget: int) -> None:
    """Walk every branch of a one-dimensional manifold (n − m = 1), warm-starting along each curve.

    The budget (stage-1 solves) is split across the branches by length: their
    :meth:`~SelfMotionManifold.feasible_length` (with ``skip_infeasible``; else the length where
    poses exist), so that a component with no feasible pose costs no solve. The spacing is
    h = (total length) / budget and each branch gets max(1, round(L / h)) equally spaced α (at
    most ``budget`` on a branch with no feasible pose), α = 0 among them; the unreachable and the
    infeasible ones are recorded first, without a solve. Every run of consecutive solvable α is
    then walked from its middle outwards in both directions: batch 0 holds the middle α of every
    run (cold starts), batch j the α j steps to either side of it, so each solve warm-starts from
    its neighbour's solution (the runner warm-starts from the nearest α of earlier batches) while
    two walks per run, on every component at once, keep the executor busy. About ``budget``
    stage-1 solves in all.
    """
    skip = runner.skip_infeasible
    lengths = [np.diff(manifold.alpha_range(b))[0] for b in manifold.branches]
    usable = [manifold.feasible_length(b, limits=skip) for b in manifold.branches]
    h = (sum(usable) or sum(lengths)) / budget  # nothing feasible: every start is recorded, none solved
    levels: list[list[tuple[np.ndarray, int]]] = []
    skipped = []
    for b, use in zip(manifold.branches, usable, strict=True):
        lo, hi = manifold.alpha_range(b)
        k = max(1, round((hi - lo) / h))
        k = k if use > 0 else min(k, budget)  # a branch with no feasible pose: checked, not solved
        alphas = lo + (hi - lo) * np.arange(k) / k
        ok = []
        for a in alphas:
            try:
                ok.append(not skip or manifold.feasible(manifold.theta(a, b)))
            except PoseError:
                ok.append(False)
        skipped += [(np.array([alphas[i]]), b) for i in range(k) if not ok[i]]
        for run in _runs(ok):
            mid = len(run) // 2
            for j in range(max(mid, len(run) - mid - 1) + 1):
                if len(levels) <= j:
                    levels.append([])
                side = [mid + j] + ([mid - j] if j > 0 else [])
                levels[j] += [(np.array([alphas[run[i]]]), b) for i in side if 0 <= i < len(run)]
    if skipped:
        runner.run(skipped)
    for batch in levels:
        runner.run(batch)


def _runs(ok: list[bool]) -> list[list[int]]:
    """The runs of consecutive True indices of a cyclic list, each in order along the cycle."""
    k = len(ok)
    if all(ok):
        return [list(range(k))]
    first = next((i for i in range(k) if not ok[i]), 0)
    runs, cur = [], []
    for j in range(1, k + 1):
        i = (first + j) % k
        if ok[i]:
            cur.append(i)
        elif cur:
            runs.append(cur)
            cur = []
    return runs + ([cur] if cur else [])


def _local_minima(evaluations: list[Evaluation]) -> list[Evaluation]:
    """The solved evaluations no worse than their neighbours along α on their branch (cyclic), best first."""
    out = []
    for b in sorted({e.branch for e in evaluations}):
        row = sorted((e for e in evaluations if e.branch == b), key=lambda e: e.alpha)
        for i, e in enumerate(row):
            if not np.isfinite(e.cost) or e.v is None:
                continue
            if e.cost <= row[i - 1].cost and e.cost <= row[(i + 1) % len(row)].cost:
                out.append(e)
    return sorted(out, key=lambda e: (not e.success, e.cost))


def solve_free_pose_one(
    problem: Problem,
    fingerprint: str | None,
    theta0,
    guess_v,
    max_iter: int = SEARCH_MAX_ITER["direct"],
    compiled: bool | None = None,
) -> dict:
    """The free-initial-pose direct solve from θ(t₀) (run in a worker; module level so that it pickles).

    Args:
        problem: The problem.
        fingerprint: ``problem.fingerprint()`` when run in a worker process (None: solve on ``problem``).
        theta0: The start pose [rad], shape (n,).
        guess_v: Node controls V (N+1, n − m) to start from (integrated from ``theta0``), or None.
        max_iter: IPOPT's iteration limit.
        compiled: ``compiled=`` of the direct solve.

    Returns:
        The fields of an :class:`Evaluation` that the solve fills in, and ``"theta0"``: the
        optimized initial pose [rad] as a list.
    """
    from ._solver_call import raise_interrupts
    from .direct import solve_direct

    problem = worker_problem(problem, fingerprint)
    with raise_interrupts():  # a Ctrl-C inside a CasADi call can surface as a SystemError
        sol = solve_direct(
            problem,
            theta0=np.asarray(theta0, float),
            free_initial_pose=True,
            initial_guess=None if guess_v is None else np.asarray(guess_v, float),
            ipopt_options={"max_iter": max_iter},
            compiled=compiled,
        )
    return {
        "cost": float(sol.cost) if np.isfinite(sol.cost) else float("inf"),
        "success": bool(sol.converged),
        "status": sol.status,
        "iterations": int(sol.iterations),
        "solve_time": float(sol.solve_time),
        "v": sol.v.tolist(),
        "theta0": sol.theta[0].tolist(),
    }


def _free_pose_solves(
    runner: Runner, jobs: list, finished: Callable, max_iter: int = SEARCH_MAX_ITER["direct"]
) -> None:
    """Free-initial-pose solves of ``jobs`` = [(key, theta0, guess_v)] on the runner's executor.

    ``finished(key, result)`` is called as each one finishes, with the dict of
    :func:`solve_free_pose_one` or the exception its solve raised. A worker that dies is reported
    and its job solved here; the rest then run here too (as in the runner). KeyboardInterrupt
    cancels what has not started and propagates.
    """

    def here(job):
        try:
            return solve_free_pose_one(runner.problem, None, job[1], job[2], max_iter, runner.compiled)
        except Exception as err:  # a failed solve is recorded, the search goes on
            return err

    if runner.executor is None:
        for job in jobs:
            finished(job[0], here(job))
        return
    futures = {
        runner.executor.submit(
            solve_free_pose_one, runner.problem, runner.worker_key, job[1], job[2], max_iter, runner.compiled
        ): job
        for job in jobs
    }
    try:
        for fut in cf.as_completed(futures):
            job = futures[fut]
            try:
                res = fut.result()
            except cf.BrokenExecutor as err:
                warnings.warn(
                    f"a stage-2 worker died ({err!r}); solving its free-pose job here and the rest serially",
                    stacklevel=4,
                )
                runner.executor = None
                runner.retried += 1
                res = here(job)
            except Exception as err:
                res = err
            finished(job[0], res)
    except BaseException:
        for fut in futures:
            fut.cancel()
        raise


def _multistart(runner: Runner, starts: np.ndarray) -> None:
    """One free-initial-pose solve from each pose of the spread set ``starts`` (K, n), the best kept.

    Evaluation k has α = (k,) (the index of its start pose in ``starts``, which the checkpoint's
    fingerprint holds), branch 0, and θ(t₀) the *optimized* initial pose the solve ended at, so
    that its controls V integrate from it to its cost. Every solve starts from the pseudoinverse
    motion (v = 0): no warm starts, so all K run at once on the executor; each stops after
    :data:`MULTISTART_MAX_ITER` iterations.
    """
    out: dict[int, Evaluation] = {}
    jobs = []
    for k, th in enumerate(starts):
        key = evaluation_key([float(k)], 0)
        done = runner.store.done.get(key)
        if done is not None and done.status != "interrupted":
            out[k] = done
            runner.n_reused += 1
        else:
            jobs.append((k, np.asarray(th, float), None))

    def finished(k, res):
        if isinstance(res, dict) and res.get("status") == "interrupted":
            raise KeyboardInterrupt  # a solve stopped early is not an evaluation
        th = np.asarray(starts[k], float)
        if isinstance(res, dict):
            res = dict(res)
            th = np.asarray(res.pop("theta0"), float)
        runner._finish(k, (np.array([float(k)]), 0, th, None), res, out)

    try:
        _free_pose_solves(runner, jobs, finished, MULTISTART_MAX_ITER)
    finally:  # an interrupted multistart keeps what finished, in the order of the spread set
        runner.evaluations += [out[k] for k in sorted(out)]


def _refine_few(problem: Problem, runner: Runner, result: SearchResult, count: int) -> SearchResult:
    """Refine the ``count`` best local minima of a sweep (in parallel) and keep the best.

    Only minima within :data:`SWEEP_REFINE_WITHIN` of the best cost are refined: a basin that
    much worse is not won back by moving the pose within it.

    Direct: the free-initial-pose solve warm-started from each evaluation's solution; indirect:
    :func:`_refine_indirect`. A refinement replaces ``best`` when it converged, costs no more and
    succeeds (or ``best`` did not succeed either). Interrupted, it returns ``result`` unrefined
    with ``complete=False``.
    """
    from dataclasses import replace

    minima = _local_minima(result.evaluations)
    limit = (1 + SWEEP_REFINE_WITHIN) * min((e.cost for e in minima), default=np.inf)
    picks = [e for e in minima if e.cost <= limit][:count]
    if not picks:
        return result
    found: list[Solution] = []

    def finished(e, res):
        if isinstance(res, dict) and res.get("status") == "interrupted":
            raise KeyboardInterrupt
        if isinstance(res, dict):
            found.append(
                Solution.from_controls(
                    problem,
                    np.asarray(res["v"]),
                    theta0=np.asarray(res["theta0"]),
                    converged=res["status"] == "converged",
                    status=res["status"],
                    message=f"free-initial-pose refinement of alpha = {list(e.alpha)}, branch {e.branch}",
                    solver="direct:penalty:free-pose",
                    iterations=res["iterations"],
                    solve_time=res["solve_time"],
                )
            )

    try:
        if result.solver == "direct":
            _free_pose_solves(runner, [(e, np.asarray(e.theta0), np.asarray(e.v)) for e in picks], finished)
        else:
            for e in picks:
                guess = Solution.from_controls(
                    problem,
                    np.asarray(e.v),
                    theta0=np.asarray(e.theta0),
                    converged=e.success,
                    status=e.status,
                    message="a local minimum of the sweep",
                    solver="stage2:indirect",
                )
                found.append(_refine_indirect(problem, result.manifold, guess))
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
    return replace(result, best=best, alpha=alpha, branch=branch, theta0=best.theta[0].copy())


def _result(problem, runner, manifold, method, solver, complete, refine) -> SearchResult:
    from .direct import solve_direct

    done = [e for e in runner.evaluations if np.isfinite(e.cost)]
    if not done and not complete:
        raise KeyboardInterrupt  # interrupted before anything finished: nothing to return
    if not done:
        raise SearchError(
            f"stage 2 found no initial pose it could solve from ({len(runner.evaluations)} evaluations: "
            f"{', '.join(sorted({e.status for e in runner.evaluations})) or 'none'})"
        )
    best_e = min(done, key=lambda e: (not e.success, e.cost))
    theta0 = np.asarray(best_e.theta0)
    guess = Solution.from_controls(
        problem,
        np.asarray(best_e.v),
        theta0=theta0,
        converged=best_e.success,
        status=best_e.status,
        message="best evaluation of the search",
        solver=f"stage2:{solver}",
        iterations=best_e.iterations,
        solve_time=best_e.solve_time,
    )
    best = guess
    if refine and complete:  # no refinement after an interrupt: return promptly
        try:
            if solver == "direct":
                ref = solve_direct(
                    problem,
                    theta0=theta0,
                    free_initial_pose=True,
                    initial_guess=guess,
                    compiled=runner.compiled,
                )
            else:
                ref = _refine_indirect(problem, manifold, guess)
        except (KeyboardInterrupt, SystemError) as err:
            if not is_interrupt(err):
                raise
            complete, ref = False, guess
            warnings.warn(
                "stage-2 refinement interrupted; returning the best evaluation unrefined", stacklevel=3
            )
        if ref.converged and ref.cost <= guess.cost:
            best = ref
    alpha, branch = manifold.coordinates(best.theta[0])
    return SearchResult(
        best=best,
        alpha=alpha,
        branch=branch,
        theta0=best.theta[0].copy(),
        evaluations=list(runner.evaluations),
        best_evaluation=best_e,
        method=method,
        solver=solver,
        n_computed=runner.n_computed,
        n_reused=runner.n_reused,
        complete=complete,
        failures=list(runner.failures),
        retried=runner.retried,
        manifold=manifold,
    )


def _refine_indirect(pb: Problem, manifold: SelfMotionManifold, guess: Solution, steps: int = 20) -> Solution:
    """Descend Q*_min along Γ with the costate gradient (:func:`~redres.initial_pose_gradient`)."""
    from .indirect import initial_pose_gradient, solve_indirect

    sol = solve_indirect(pb, "lbfgs", theta0=guess.theta[0], initial_guess=guess)
    step = 0.05
    for _ in range(steps):
        g = initial_pose_gradient(sol)
        if np.linalg.norm(g) < 1e-6:
            break
        z = np.array(pb.model.null_basis(sol.theta[0]))
        while step > 1e-6:
            try:
                th = manifold.project(sol.theta[0] - step * z.T @ (g / np.linalg.norm(g)))
            except PoseError:
                step /= 2
                continue
            trial = solve_indirect(pb, "lbfgs", theta0=th, initial_guess=sol)
            if trial.cost < sol.cost:
                sol, step = trial, step * 1.5
                break
            step /= 2
        else:
            break
    return sol
