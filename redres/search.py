r"""Stage 2 (Section 4.2): the initial pose of globally least cost on the self-motion manifold.

Q*_min(α) is the stage-1 optimum from θ(t₀) = θ(α). :func:`search_initial_pose` evaluates it
over Γ(x(t₀)) by the paper's grid search, by evolutionary programming (EP, as the paper
suggests) or by CMA-ES, then refines the best pose locally.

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
from ._checkpoint import Checkpoint, Evaluation
from ._runner import SEARCH_MAX_ITER, Runner
from ._solver_call import sigint_guard
from .exceptions import InvalidOptionError, MissingDependencyError, PoseError, SearchError
from .kinematics import function_hash
from .manifold import SelfMotionManifold
from .problem import Problem, _duration
from .solution import Solution

__all__ = ["METHODS", "Evaluation", "SearchResult", "search_initial_pose"]

METHODS = ("grid", "ep", "cma")
SOLVERS = ("direct", "indirect")
#: Default grid points per branch (n − m = 1; 6 per dimension for n − m >= 2).
DEFAULT_GRID = 72
#: Default number of stage-1 solves of EP and CMA-ES.
DEFAULT_BUDGET = 48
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
) -> SearchResult:
    """Find the initial pose θ(t₀) on Γ(x(t₀)) whose stage-1 optimum Q*_min is least.

    Args:
        problem: The problem; its θ(t₀) only fixes the task start and seeds the numeric manifold.
        method: ``"grid"`` (the paper's conventional search), ``"ep"`` (evolutionary
            programming, Fogel style) or ``"cma"`` (CMA-ES, needs the ``cma`` package and n − m >= 2).
        budget: Grid: points per branch, default 72 (per dimension for n − m >= 2, default 6).
            EP and CMA: number of stage-1 solves, default 48. A search of more than
            :data:`MAX_EVALUATIONS` solves (grid: branches × budget^(n − m)) is refused.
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
    if budget is None:
        budget = DEFAULT_BUDGET if method != "grid" else (DEFAULT_GRID if manifold.dim == 1 else 6)
    total = _check_evaluations(problem, method, budget, len(manifold.branches), manifold.dim)
    store = Checkpoint(checkpoint, search_fingerprint(problem, solver, manifold))
    bar = _progress_bar(total, progress, f"stage 2 ({method})")
    if skip_infeasible is None:
        skip_infeasible = problem.has_state_penalty
    runner = Runner(problem, manifold, solver, executor, store, bar, callback, bool(skip_infeasible))
    complete = True
    with sigint_guard(first_only=True):  # a repeated Ctrl-C waits for the interrupted search to wrap up
        try:
            if method == "grid":
                cands = manifold.grid(budget)
                for k in range(0, len(cands), batch_size):
                    runner.run(cands[k : k + batch_size])
            elif method == "ep":
                _ep(runner, manifold, budget, np.random.default_rng(seed))
            else:
                _cma(runner, manifold, budget, seed)
        except KeyboardInterrupt:
            complete = False
            warnings.warn(
                f"stage-2 search interrupted after {len(runner.evaluations)} evaluations; "
                "returning the best so far (unrefined)",
                stacklevel=2,
            )
        finally:
            if bar is not None:
                bar.close()
        return _result(problem, runner, manifold, method, solver, complete, refine)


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


def search_fingerprint(problem: Problem, solver: str, manifold: SelfMotionManifold) -> str:
    """What a checkpoint's evaluations depend on: the problem, the stage-1 solver, the manifold.

    The manifold's part is its kind, the task's start point and its coordinates: the chart
    (reference pose and basis) for n − m >= 2, the traced components for the numeric n − m = 1,
    so that an α is only ever reused for the pose it meant.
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
                ref = solve_direct(problem, theta0=theta0, free_initial_pose=True, initial_guess=guess)
            else:
                ref = _refine_indirect(problem, manifold, guess)
        except KeyboardInterrupt:
            complete, ref = False, guess
            warnings.warn(
                "stage-2 refinement interrupted; returning the best evaluation unrefined", stacklevel=3
            )
        if ref.success and ref.cost <= guess.cost:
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
