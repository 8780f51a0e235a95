r"""Stage 2 (Section 4.2): the initial pose of globally least cost on the self-motion manifold.

Q*_min(α) is the stage-1 optimum from θ(t₀) = θ(α). :func:`search_initial_pose` evaluates it
over Γ(x(t₀)) by the paper's grid search, by evolutionary programming (EP, as the paper
suggests) or by CMA-ES, then refines the best pose locally.

Evaluations run in *batches*. Each evaluation warm-starts from the nearest α solved in an
earlier batch, so the inputs of every solve, and therefore the results, do not depend on the
executor or on the order in which workers finish. A checkpoint file records every finished
evaluation as one JSON line; a rerun with the same file reuses them.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import os
import warnings
from collections.abc import Callable
from concurrent.futures import BrokenExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .exceptions import FileFormatError, InvalidOptionError, PoseError
from .manifold import SelfMotionManifold
from .problem import Problem
from .solution import Solution

__all__ = ["METHODS", "Evaluation", "SearchResult", "search_initial_pose"]

METHODS = ("grid", "ep", "cma")
SOLVERS = ("direct", "indirect")
#: Default grid points per branch (n − m = 1; 6 per dimension for n − m >= 2).
DEFAULT_GRID = 72
#: Default number of stage-1 solves of EP and CMA-ES.
DEFAULT_BUDGET = 48
CHECKPOINT_KIND = "redres.checkpoint"
CHECKPOINT_VERSION = 1


@dataclass(frozen=True)
class Evaluation:
    """One stage-1 solve from θ(t₀) = θ(α).

    Attributes:
        alpha: Manifold coordinates α, shape (n − m,).
        branch: The manifold branch (elbow sign or component index).
        theta0: The initial pose [rad], shape (n,).
        cost: Q*_min(α) (inf where the solve failed or no pose has this α).
        success: Whether the stage-1 solver converged.
        status: The solver's status, or ``unreachable`` / ``error: ...``.
        feasible: Whether θ(t₀) itself is within the joint limits and clear of obstacles.
        iterations: Iterations of the stage-1 solve.
        solve_time: Seconds of the stage-1 solve.
        u: The optimal controls (N, n) as nested lists (kept for warm starts), or None.
    """

    alpha: tuple[float, ...]
    branch: int
    theta0: tuple[float, ...]
    cost: float
    success: bool
    status: str
    feasible: bool
    iterations: int = 0
    solve_time: float = 0.0
    u: list | None = field(default=None, repr=False, compare=False)

    @property
    def key(self) -> tuple:
        return _key(self.alpha, self.branch)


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


def _key(alpha, branch) -> tuple:
    return (int(branch), *(round(float(a), 10) for a in np.atleast_1d(alpha)))


#: Iteration limit of each stage-1 solve inside a search (IPOPT or L-BFGS).
SEARCH_MAX_ITER = {"direct": 300, "indirect": 1000}


_WORKER_MODELS: dict[str, object] = {}


def _solve_one(problem: Problem, theta0, solver: str, guess_u):
    """Solve stage 1 from θ(t₀) (run in a worker; module level so that it pickles).

    A problem arrives in a worker without its model (it does not pickle); the worker keeps one
    model (and its NLP) per problem fingerprint, so that it builds them once, not once per task.
    """
    from .direct import solve_direct
    from .indirect import solve_indirect

    if "model" not in problem.__dict__:
        key = _fingerprint(problem, solver, None)
        if key in _WORKER_MODELS:
            problem.__dict__["model"] = _WORKER_MODELS[key]
        else:
            _WORKER_MODELS[key] = problem.model
    pb = problem.replace(theta0=theta0)
    guess = (
        None
        if guess_u is None
        else Solution.from_controls(
            pb, np.asarray(guess_u), success=False, status="guess", message="", solver="guess"
        )
    )
    if solver == "direct":
        sol = solve_direct(pb, initial_guess=guess, ipopt_options={"max_iter": SEARCH_MAX_ITER["direct"]})
    else:
        sol = solve_indirect(pb, "lbfgs", initial_guess=guess, max_iter=SEARCH_MAX_ITER["indirect"])
    return {
        "cost": float(sol.cost) if np.isfinite(sol.cost) else float("inf"),
        "success": bool(sol.success),
        "status": sol.status,
        "iterations": int(sol.iterations),
        "solve_time": float(sol.solve_time),
        "u": sol.u.tolist(),
    }


class _Checkpoint:
    """A JSON-lines file of finished evaluations, appended to as they finish."""

    def __init__(self, path, fingerprint: str):
        self.path = None if path is None else Path(path)
        self.fingerprint = fingerprint
        self.done: dict[tuple, Evaluation] = {}
        if self.path is None:
            return
        header = {"kind": CHECKPOINT_KIND, "version": CHECKPOINT_VERSION, "fingerprint": fingerprint}
        if not self.path.exists() or self.path.stat().st_size == 0:
            self._append(header)
            return
        text = self.path.read_text()
        lines = text.splitlines()
        try:
            head = json.loads(lines[0])
        except (json.JSONDecodeError, IndexError) as e:
            raise FileFormatError(f"{self.path}: not a redres checkpoint (bad header)") from e
        if head.get("kind") != CHECKPOINT_KIND or head.get("version") != CHECKPOINT_VERSION:
            raise FileFormatError(f"{self.path}: not a redres checkpoint of version {CHECKPOINT_VERSION}")
        if head.get("fingerprint") != fingerprint:
            raise FileFormatError(
                f"{self.path}: the checkpoint belongs to another problem or solver; use a new file"
            )
        for i, line in enumerate(lines[1:], start=2):
            try:
                e = Evaluation(**json.loads(line))
            except (json.JSONDecodeError, TypeError) as err:
                warnings.warn(
                    f"{self.path}: line {i} is corrupt or truncated and was skipped ({err})", stacklevel=3
                )
                continue
            self.done[e.key] = e
        if not text.endswith("\n"):  # a line cut by a crash: start the next one on its own line
            with open(self.path, "a") as f:
                f.write("\n")

    def _append(self, record: dict) -> None:
        if self.path is None:
            return
        with open(self.path, "a") as f:
            f.write(json.dumps(record) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def add(self, e: Evaluation) -> None:
        self.done[e.key] = e
        self._append(e.__dict__ | {"alpha": list(e.alpha), "theta0": list(e.theta0)})


class _Runner:
    """Evaluates batches of (α, branch): warm starts, executor, checkpoint, progress."""

    def __init__(
        self, problem, manifold, solver, executor, checkpoint, progress_bar, callback, skip_infeasible
    ):
        self.problem, self.manifold, self.solver = problem, manifold, solver
        self.skip_infeasible = skip_infeasible
        self.executor, self.store, self.bar, self.callback = executor, checkpoint, progress_bar, callback
        self.evaluations: list[Evaluation] = []
        self.failures: list[Evaluation] = []
        self.n_computed = self.n_reused = self.retried = 0

    def _period(self, branch) -> float:
        lo, hi = self.manifold.alpha_range(branch)
        return hi - lo

    def _guess(self, alpha, branch):
        """Controls of the nearest α already solved (earlier batches only), on the same branch."""
        best, dist = None, np.inf
        for e in self.evaluations:
            if e.branch != branch or not e.success or e.u is None:
                continue
            d = np.abs(np.asarray(e.alpha) - alpha)
            if self.manifold.dim == 1:
                d = np.minimum(d, self._period(branch) - d)
            d = float(np.linalg.norm(d))
            if d < dist:
                best, dist = e, d
        return None if best is None else best.u

    def run(self, batch: list[tuple[np.ndarray, int]]) -> list[Evaluation]:
        """Evaluate one batch; returns its evaluations in order (KeyboardInterrupt propagates)."""
        out: dict[int, Evaluation] = {}
        jobs = {}
        for i, (alpha, branch) in enumerate(batch):
            alpha = np.atleast_1d(np.asarray(alpha, float))
            key = _key(alpha, branch)
            if key in self.store.done:
                out[i] = self.store.done[key]
                self.n_reused += 1
                continue
            try:
                th0 = self.manifold.theta(alpha, branch)
            except PoseError:
                out[i] = Evaluation(tuple(alpha), branch, (), float("inf"), False, "unreachable", False)
                continue
            if self.skip_infeasible and not self.manifold.feasible(th0):
                out[i] = Evaluation(
                    tuple(alpha), branch, tuple(th0.tolist()), float("inf"), False, "infeasible start", False
                )
                continue
            jobs[i] = (alpha, branch, th0, self._guess(alpha, branch))
        try:
            self._solve(jobs, out)
        finally:  # an interrupted batch keeps what finished
            done = [out[i] for i in range(len(batch)) if i in out]
            self.evaluations += done
        return done

    def _finish(self, i, job, result, out) -> None:
        alpha, branch, th0, _ = job
        if isinstance(result, BaseException):
            e = Evaluation(
                tuple(alpha),
                branch,
                tuple(th0),
                float("inf"),
                False,
                f"error: {type(result).__name__}: {result}",
                self.manifold.feasible(th0),
            )
            self.failures.append(e)
        else:
            e = Evaluation(
                tuple(alpha), branch, tuple(th0.tolist()), feasible=self.manifold.feasible(th0), **result
            )
            self.store.add(e)
            self.n_computed += 1
        out[i] = e
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(
                best=f"{min((x.cost for x in self.evaluations + list(out.values())), default=np.inf):.5g}"
            )
        if self.callback is not None:
            self.callback(e)

    def _solve_here(self, job):
        try:
            return _solve_one(self.problem, job[2], self.solver, job[3])
        except Exception as err:  # a failed solve is recorded, the search goes on
            return err

    def _solve(self, jobs: dict, out: dict) -> None:
        if self.executor is None:
            for i, job in jobs.items():
                self._finish(i, job, self._solve_here(job), out)
            return
        futures = {
            self.executor.submit(_solve_one, self.problem, job[2], self.solver, job[3]): i
            for i, job in jobs.items()
        }
        try:
            for fut in cf.as_completed(futures):
                i = futures[fut]
                try:
                    res = fut.result()
                except BrokenExecutor as err:  # a worker died: retry here, then go on without the pool
                    warnings.warn(
                        f"a stage-2 worker died ({err!r}); retrying alpha = {jobs[i][0].tolist()} "
                        "here and running the rest of the search serially",
                        stacklevel=4,
                    )
                    self.executor = None
                    self.retried += 1
                    res = self._solve_here(jobs[i])
                except Exception as err:
                    res = err
                self._finish(i, jobs[i], res, out)
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def search_initial_pose(
    problem: Problem,
    method: str = "grid",
    *,
    budget: int | None = None,
    seed: int = 0,
    solver: str = "direct",
    executor: cf.Executor | None = None,
    checkpoint: str | os.PathLike | None = None,
    progress: bool = True,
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
            EP and CMA: number of stage-1 solves, default 48.
        seed: Random seed (EP, CMA); the search is deterministic for a given seed.
        solver: ``"direct"`` (IPOPT) or ``"indirect"`` (L-BFGS on the discrete adjoint).
        executor: A ``concurrent.futures.Executor`` (``ProcessPoolExecutor``, dask's
            ``Client.get_executor()``) to run the solves; None runs them here.
        checkpoint: A JSON-lines file; finished evaluations are appended as they finish and
            reused on a rerun.
        progress: Show a progress bar (tqdm, when installed).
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
        A :class:`SearchResult`. Interrupted (Ctrl-C), it returns the best so far with
        ``complete=False``; every finished evaluation is already in the checkpoint.
    """
    if method not in METHODS:
        raise InvalidOptionError(f"unknown method {method!r}; choose one of: {', '.join(METHODS)}")
    if solver not in SOLVERS:
        raise InvalidOptionError(f"unknown solver {solver!r}; choose one of: {', '.join(SOLVERS)}")
    if budget is not None and (
        isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget < 2
    ):
        raise InvalidOptionError(f"budget must be an integer >= 2, got {budget!r}")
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
            raise InvalidOptionError(
                "method='cma' needs the cma package: pip install 'redres[search]'"
            ) from e
    if budget is None:
        budget = DEFAULT_BUDGET if method != "grid" else (DEFAULT_GRID if manifold.dim == 1 else 6)
    fingerprint = _fingerprint(problem, solver, manifold)
    store = _Checkpoint(checkpoint, fingerprint)
    total = len(manifold.branches) * budget**manifold.dim if method == "grid" else budget
    bar = _progress_bar(total, progress, f"stage 2 ({method})")
    if skip_infeasible is None:
        skip_infeasible = problem.has_state_penalty
    runner = _Runner(problem, manifold, solver, executor, store, bar, callback, bool(skip_infeasible))
    complete = True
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
            "returning the best so far",
            stacklevel=2,
        )
    finally:
        if bar is not None:
            bar.close()
    return _result(problem, runner, manifold, method, solver, complete, refine)


def _progress_bar(total, progress, desc):
    if not progress:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=desc, unit="solve")


def _fingerprint(problem: Problem, solver: str, manifold: SelfMotionManifold | None) -> str:
    d = problem.describe()
    d.pop("theta0")
    d |= {"solver": solver}
    if manifold is not None:
        d |= {"manifold": manifold.kind, "x0": manifold.x0.tolist()}
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def _ep(runner: _Runner, manifold: SelfMotionManifold, budget: int, rng: np.random.Generator) -> None:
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


def _cma(runner: _Runner, manifold: SelfMotionManifold, budget: int, seed: int) -> None:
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
    if not done:
        raise PoseError("stage 2 found no initial pose it could solve from", float("nan"), 0.0)
    best_e = min(done, key=lambda e: (not e.success, e.cost))
    pb = problem.replace(theta0=np.asarray(best_e.theta0))
    guess = Solution.from_controls(
        pb,
        np.asarray(best_e.u),
        success=best_e.success,
        status=best_e.status,
        message="best evaluation of the search",
        solver=f"stage2:{solver}",
        iterations=best_e.iterations,
        solve_time=best_e.solve_time,
    )
    best = guess
    if refine:
        if solver == "direct":
            ref = solve_direct(pb, free_initial_pose=True, initial_guess=guess)
        else:
            ref = _refine_indirect(pb, manifold, best_e, guess)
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


def _refine_indirect(
    pb: Problem, manifold: SelfMotionManifold, best_e: Evaluation, guess: Solution, steps: int = 20
) -> Solution:
    """Descend Q*_min along Γ with the costate gradient (:func:`~redres.initial_pose_gradient`)."""
    from .indirect import initial_pose_gradient, solve_indirect

    sol = solve_indirect(pb, "lbfgs", initial_guess=guess)
    step = 0.05
    for _ in range(steps):
        g = initial_pose_gradient(sol)
        if np.linalg.norm(g) < 1e-6:
            break
        z = np.array(pb.model.Z(sol.theta[0]))
        while step > 1e-6:
            try:
                th = manifold._project(sol.theta[0] - step * z.T @ (g / np.linalg.norm(g)))
            except PoseError:
                step /= 2
                continue
            trial = solve_indirect(pb.replace(theta0=th), "lbfgs", initial_guess=sol)
            if trial.cost < sol.cost:
                sol, step = trial, step * 1.5
                break
            step /= 2
        else:
            break
    return sol
