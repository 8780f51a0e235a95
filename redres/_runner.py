"""The stage-2 runner (private): batches of stage-1 solves, warm starts, executors, retries.

Evaluations run in *batches*. Each evaluation warm-starts from the nearest α solved in an
earlier batch, so the inputs of every solve, and therefore the results, do not depend on the
executor or on the order in which workers finish. A worker that dies is reported, its α solved
again in this process, and the rest of the search runs serially.

Threads share the problem and its model (``ThreadPoolExecutor`` works: the IPOPT call has a
memory object of its own per solve, see ``redres._solver_call``). An interrupted solve (Ctrl-C,
a ``KeyboardInterrupt`` from the solve or from a worker, or a result with status
``interrupted``) is never recorded: the interrupt propagates and a resume solves that α again.
"""

from __future__ import annotations

import concurrent.futures as cf
import warnings
from concurrent.futures import BrokenExecutor

import numpy as np

from ._checkpoint import Evaluation, evaluation_key
from ._solver_call import raise_interrupts
from .exceptions import JointLimitWarning, PoseError, SingularityWarning
from .problem import Problem
from .solution import DEGENERATE_BASIS

__all__ = ["SEARCH_MAX_ITER", "Runner", "ignore_per_start_warnings", "solve_one", "worker_problem"]

#: Iteration limit of each stage-1 solve inside a search (IPOPT or L-BFGS).
SEARCH_MAX_ITER = {"direct": 300, "indirect": 1000}

#: In a worker process: the first problem received with each fingerprint, so that its model and
#: NLP are built once per worker, not once per task (a problem pickles without its model).
_WORKER_PROBLEMS: dict[str, Problem] = {}


def worker_problem(problem: Problem, fingerprint: str | None) -> Problem:
    """The problem a stage-2 task solves on: ``problem`` itself (``fingerprint`` None, this
    process), or in a worker process the first one received with that fingerprint. A worker
    process also ignores :class:`~redres.JointLimitWarning` and the degenerate-basis
    :class:`~redres.SingularityWarning` from then on, as the search does in its own process
    (per-start noise: each start's outcome is in its Evaluation)."""
    if fingerprint is None:
        return problem
    ignore_per_start_warnings()
    return _WORKER_PROBLEMS.setdefault(fingerprint, problem)


def ignore_per_start_warnings() -> None:
    """Ignore, from now on (in the current warning filters), the warnings that a stage-1 solve
    gives about its start pose: a search records each start's outcome in its Evaluation."""
    warnings.filterwarnings("ignore", category=JointLimitWarning)
    warnings.filterwarnings("ignore", message=DEGENERATE_BASIS, category=SingularityWarning)


def solve_one(
    problem: Problem, fingerprint: str | None, theta0, solver: str, guess_v, compiled: bool | None = None
) -> dict:
    """Solve stage 1 from θ(t₀) (run in a worker; module level so that it pickles).

    Args:
        problem: The problem.
        fingerprint: ``problem.fingerprint()`` when run in a worker (None: solve on ``problem``).
        theta0: The start pose [rad], shape (n,).
        solver: ``"direct"`` or ``"indirect"``.
        guess_v: Node controls V (N+1, n − m) to warm-start from, or None.
        compiled: ``compiled=`` of the direct solve (None: the cached kernels if any; False: never).

    Returns:
        The fields of an :class:`~redres.search.Evaluation` that the solve fills in.
    """
    from .direct import solve_direct
    from .indirect import solve_indirect

    problem = worker_problem(problem, fingerprint)
    guess = None if guess_v is None else np.asarray(guess_v, float)
    with raise_interrupts():  # a Ctrl-C inside a CasADi call can surface as a SystemError
        if solver == "direct":
            sol = solve_direct(
                problem,
                theta0=theta0,
                initial_guess=guess,
                ipopt_options={"max_iter": SEARCH_MAX_ITER["direct"]},
                compiled=compiled,
            )
        else:
            sol = solve_indirect(
                problem, "lbfgs", theta0=theta0, initial_guess=guess, max_iter=SEARCH_MAX_ITER["indirect"]
            )
        return {
            "cost": float(sol.cost) if np.isfinite(sol.cost) else float("inf"),
            "success": bool(sol.converged),  # the stage-1 solver's convergence; the best gets a verdict
            "status": sol.status,
            "iterations": int(sol.iterations),
            "solve_time": float(sol.solve_time),
            "v": sol.v.tolist(),
        }


class Runner:
    """Evaluates batches of (α, branch): warm starts, executor, checkpoint, progress."""

    def __init__(
        self,
        problem,
        manifold,
        solver,
        executor,
        checkpoint,
        progress_bar,
        callback,
        skip_infeasible,
        compiled: bool | None = None,
    ):
        self.problem, self.manifold, self.solver = problem, manifold, solver
        self.compiled = compiled  # compiled= of every direct solve
        self.skip_infeasible = skip_infeasible
        self.executor, self.store, self.bar, self.callback = executor, checkpoint, progress_bar, callback
        self.evaluations: list[Evaluation] = []
        self.failures: list[Evaluation] = []
        self.n_computed = self.n_reused = self.retried = 0
        self.fingerprint = problem.fingerprint()
        # threads solve on the runner's problem itself; processes keep one copy per fingerprint
        self.worker_key = None if isinstance(executor, cf.ThreadPoolExecutor) else self.fingerprint

    def _period(self, branch) -> float:
        lo, hi = self.manifold.alpha_range(branch)
        return hi - lo

    def _guess(self, alpha, branch):
        """Controls of the nearest α already solved (earlier batches only), on the same branch."""
        best, dist = None, np.inf
        for e in self.evaluations:
            if e.branch != branch or not e.success or e.v is None:
                continue
            d = np.abs(np.asarray(e.alpha) - alpha)
            if self.manifold.dim == 1:
                d = np.minimum(d, self._period(branch) - d)
            d = float(np.linalg.norm(d))
            if d < dist:
                best, dist = e, d
        return None if best is None else best.v

    def run(self, batch: list[tuple[np.ndarray, int]]) -> list[Evaluation]:
        """Evaluate one batch; returns its evaluations in order (KeyboardInterrupt propagates)."""
        out: dict[int, Evaluation] = {}
        jobs = {}
        for i, (alpha, branch) in enumerate(batch):
            alpha = np.atleast_1d(np.asarray(alpha, float))
            key = evaluation_key(alpha, branch)
            if key in self.store.done and self.store.done[key].status != "interrupted":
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
        if isinstance(result, dict) and result.get("status") == "interrupted":
            raise KeyboardInterrupt  # a solve stopped early is not an evaluation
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
            return solve_one(self.problem, None, job[2], self.solver, job[3], self.compiled)
        except Exception as err:  # a failed solve is recorded, the search goes on
            return err

    def _solve(self, jobs: dict, out: dict) -> None:
        if self.executor is None:
            for i, job in jobs.items():
                self._finish(i, job, self._solve_here(job), out)
            return
        futures = {
            self.executor.submit(
                solve_one, self.problem, self.worker_key, job[2], self.solver, job[3], self.compiled
            ): i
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
