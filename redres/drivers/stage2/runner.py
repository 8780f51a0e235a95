"""The stage-2 runner: batches of stage-1 solves, warm starts, executors, retries.

Evaluations run in *batches*. Each evaluation warm-starts from the nearest α solved in an
earlier batch, so the inputs of every solve, and therefore the results, do not depend on the
executor or on the order in which workers finish. A worker that dies is reported, its job solved
again in this process, and the rest of the search runs serially.

Threads share the problem and its model (``ThreadPoolExecutor`` works: the IPOPT call has a
memory object of its own per solve, see :mod:`redres.solvers.ipopt_call`). An interrupted solve
(Ctrl-C, a ``KeyboardInterrupt`` from the solve or from a worker, or a result with status
``interrupted``) is never recorded: the interrupt propagates and a resume solves that job again.
"""

from __future__ import annotations

import concurrent.futures as cf
import time
import warnings
from collections.abc import Callable, Hashable, Mapping
from concurrent.futures import BrokenExecutor
from typing import Any, NamedTuple, TypeVar

import numpy as np

from ..._interrupts import raise_interrupts
from ...exceptions import JointLimitWarning, PoseError, SingularityWarning
from ...model.problem import Problem
from ...model.problem.problem import MAX_POSE_SHIFT
from ...results.singular import DEGENERATE_BASIS
from ...results.verdict import Tolerances, judge, worst_violation
from ...solvers import kernels
from ...solvers.registry import get_solver
from ..feasible import penalized_tolerances
from .checkpoint import Evaluation, evaluation_key
from .cluster import Dispatch, task_facts

K = TypeVar("K", bound=Hashable)

__all__ = [
    "START_TOLERANCE",
    "OffStart",
    "Runner",
    "back_on_start",
    "ignore_per_start_warnings",
    "solve_task",
    "worker_problem",
]

#: Largest task error |x(t₀) − f(θ₀)| [length units] of the pose a free-initial-pose solve ended at
#: whose solve keeps its ``converged``: IPOPT's ``constr_viol_tol``. A pose farther off the task's
#: start (a solve stopped by its iteration limit mid-way) is projected back onto Γ(x(t₀)) and its
#: controls integrated from there (its cost recomputed, not converged), or dropped when it does not
#: project within MAX_POSE_SHIFT: a search never keeps, nor solves from, a pose off the task's start.
START_TOLERANCE = 1e-4


class OffStart(NamedTuple):
    """A pose the search made off the task's start, and what became of it.

    Attributes:
        where: What made it (``"evaluation alpha=[...] branch b"``, ``"refinement ..."``, ``"finish ..."``).
        distance: Its task error |x(t₀) − f(θ₀)| [length units].
        outcome: ``"projected"`` (back onto Γ, the controls integrated from there) or ``"dropped"``.
        reason: Why it was dropped (the projection's message), or "".
    """

    where: str
    distance: float
    outcome: str
    reason: str = ""


def back_on_start(problem: Problem, manifold, pose) -> tuple[np.ndarray | None, float, str]:
    """``pose`` on the task's start: itself when within 1e-10, else projected onto Γ(x(t₀)).

    Args:
        problem: The problem.
        manifold: Its :class:`~redres.SelfMotionManifold` (its projection is used).
        pose: A pose [rad], shape (n,).

    Returns:
        (the pose on Γ, or None when it does not project within
        :data:`~redres.model.problem.problem.MAX_POSE_SHIFT`; its task error before [length units];
        why it was not projected, or "").
    """
    pose = np.asarray(pose, float)
    dist = float(np.linalg.norm(problem.task_error(pose, problem.t0)))
    if not np.isfinite(dist):
        return None, dist, "the pose is not finite"
    if dist <= 1e-10:
        return pose, dist, ""
    try:
        th = manifold.project(pose)
    except PoseError as err:
        return None, dist, str(err)
    shift = float(np.linalg.norm(th - pose))
    if shift > MAX_POSE_SHIFT:
        return None, dist, f"its projection onto the task's start moves it {shift:.3g} rad (> MAX_POSE_SHIFT)"
    return th, dist, ""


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


def solve_task(
    problem: Problem,
    fingerprint: str | None,
    solver: str,
    theta0,
    guess_v,
    options: Mapping[str, Any],
    package: kernels.KernelPackage | None = None,
) -> dict:
    """One stage-1 solve of a search (run in a worker; module level so that it pickles).

    Args:
        problem: The problem.
        fingerprint: ``problem.fingerprint()`` when run in a worker (None: solve on ``problem``).
        solver: The registered solver's name.
        theta0: The start pose [rad], shape (n,).
        guess_v: Node controls V (N+1, n − m) to warm-start from, or None.
        options: The solver's options (``max_iter``, ``compiled``, ``free_initial_pose``, ...).
            ``guess_v`` reaches a solver that warm-starts from node controls only.
        package: The client's compiled kernels, installed in this worker's cache (once) first.

    Returns:
        The fields of an :class:`Evaluation` that the solve fills in (with the worker and the
        task's seconds, :func:`~redres.drivers.stage2.cluster.task_facts`, and the kernels'
        ``kernel_events`` on the worker); with ``free_initial_pose`` also ``"theta0"``, the
        optimized initial pose [rad] as a list.
    """
    started = time.perf_counter()
    if package is not None:
        kernels.install_package(package)
    problem = worker_problem(problem, fingerprint)
    spec = get_solver(solver)
    takes = guess_v is not None and "controls" in spec.warm_start
    guess = np.asarray(guess_v, float) if takes else None
    with raise_interrupts():  # a Ctrl-C inside a CasADi call can surface as a SystemError
        sol = spec(problem, theta0=np.asarray(theta0, float), initial_guess=guess, **options)
        verdict = sol.check(penalized_tolerances(problem, sol.tolerances))  # the limits it penalizes
    out = {
        "cost": float(sol.cost) if np.isfinite(sol.cost) else float("inf"),
        "converged": bool(sol.converged),
        "status": sol.status,
        "iterations": int(sol.iterations),
        "solve_time": float(sol.solve_time),
        "v": sol.v.tolist(),
        "feasible": bool(verdict.feasible),
        "violation": float(min(worst_violation(verdict), 1e300)),
    }
    if options.get("free_initial_pose"):
        out["theta0"] = sol.theta[0].tolist()
    return out | task_facts(problem, sol, started)


class Runner:
    """Evaluates batches of (α, branch): warm starts, executor, checkpoint, progress.

    Args:
        problem: The problem.
        manifold: The :class:`~redres.SelfMotionManifold` the α are coordinates on.
        solver: The registered stage-1 solver's name.
        executor: A ``concurrent.futures.Executor``, or None to solve here.
        checkpoint: The :class:`~redres.drivers.stage2.checkpoint.Checkpoint`.
        progress_bar: A tqdm-like bar (``update``, ``set_postfix``), or None.
        callback: Called with each finished :class:`Evaluation`, or None.
        skip_infeasible: Record starts outside the limits or in an obstacle without a solve.
        options: The options of every stage-1 solve (the search's ``solver_options``, and
            ``compiled`` for a solver that runs on compiled kernels).
    """

    def __init__(
        self,
        problem,
        manifold,
        solver: str,
        executor,
        checkpoint,
        progress_bar,
        callback,
        skip_infeasible: bool,
        *,
        batch_size: int,
        seed: int,
        options: Mapping[str, Any] | None = None,
    ):
        self.problem, self.manifold, self.solver = problem, manifold, solver
        #: Evaluations per batch of the grid, and the seed of the methods' own random draws.
        self.batch_size, self.seed = batch_size, seed
        self.spec = get_solver(solver)
        self.options = dict(options or {})
        self.skip_infeasible = skip_infeasible
        self.executor, self.store, self.bar, self.callback = executor, checkpoint, progress_bar, callback
        self.evaluations: list[Evaluation] = []
        self.failures: list[Evaluation] = []
        self.n_computed = self.n_reused = self.retried = 0
        #: Poses the search made off the task's start, projected back or dropped (:class:`OffStart`).
        self.off_start: list[OffStart] = []
        #: What each task receives (:func:`~redres.drivers.stage2.cluster.dispatch`); None: the problem.
        self.dispatch: Dispatch | None = None
        #: Per worker, the kernels' events its tasks reported.
        self.worker_events: dict[str, list[str]] = {}
        self.fingerprint = problem.fingerprint()
        # threads solve on the runner's problem itself; processes keep one copy per fingerprint
        self.worker_key = None if isinstance(executor, cf.ThreadPoolExecutor) else self.fingerprint

    def solve_options(self, max_iter: int | str | None = "search", **options) -> dict:
        """The options of one stage-1 solve: ``max_iter`` (``"search"``: the solver's search
        iteration limit, :attr:`SolverSpec.search_max_iter <redres.SolverSpec.search_max_iter>`;
        None: the solver's own default), the search's options, and ``options``."""
        limit = self.spec.search_max_iter if max_iter == "search" else max_iter
        return ({} if limit is None else {"max_iter": limit}) | self.options | options

    def _period(self, branch) -> float:
        lo, hi = self.manifold.alpha_range(branch)
        return hi - lo

    def _guess(self, alpha, branch):
        """Controls of the nearest α already solved (earlier batches only), on the same branch."""
        best, dist = None, np.inf
        for e in self.evaluations:
            if e.branch != branch or not e.converged or e.v is None:
                continue
            d = np.abs(np.asarray(e.alpha) - alpha)
            if self.manifold.dim == 1:
                d = np.minimum(d, self._period(branch) - d)
            d = float(np.linalg.norm(d))
            if d < dist:
                best, dist = e, d
        return None if best is None else best.v

    def reused(self, key: tuple) -> Evaluation | None:
        """The checkpoint's finished evaluation of ``key`` (counted as reused), or None."""
        done = self.store.done.get(key)
        if done is None or done.status == "interrupted":
            return None
        self.n_reused += 1
        return done

    def run(self, batch: list[tuple[np.ndarray, int]]) -> list[Evaluation]:
        """Evaluate one batch of stage-1 solves; returns its evaluations in order (KeyboardInterrupt
        propagates)."""
        out: dict[int, Evaluation] = {}
        jobs = {}
        for i, (alpha, branch) in enumerate(batch):
            alpha = np.atleast_1d(np.asarray(alpha, float))
            done = self.reused(evaluation_key(alpha, branch))
            if done is not None:
                self.record(i, done, out)
                continue
            try:
                th0 = self.manifold.theta(alpha, branch)
            except PoseError:
                self.record(
                    i, Evaluation(tuple(alpha), branch, (), float("inf"), False, "unreachable", False), out
                )
                continue
            if self.skip_infeasible and not self.manifold.feasible(th0):
                skipped = Evaluation(
                    tuple(alpha), branch, tuple(th0.tolist()), float("inf"), False, "infeasible start", False
                )
                self.record(i, skipped, out)
                continue
            jobs[i] = (alpha, branch, th0, self._guess(alpha, branch))
        options = self.solve_options()
        try:
            self.execute(
                {i: (job[2], job[3], options) for i, job in jobs.items()},
                lambda i, res: self.finish(i, jobs[i][:3], res, out),
            )
        finally:  # an interrupted batch keeps what finished
            done_ = [out[i] for i in range(len(batch)) if i in out]
            self.evaluations += done_
        return done_

    def finish(self, i: Hashable, start: tuple, result, out: dict) -> None:
        """Record the result of job ``i`` (a :func:`solve_task` dict or the exception its solve
        raised) as an Evaluation of ``start`` = (α, branch, θ(t₀)) in ``out[i]``.

        A free-initial-pose solve's Evaluation holds the pose it ended at.

        Raises:
            KeyboardInterrupt: The solve was interrupted (never an evaluation).
        """
        alpha, branch, th0 = start
        if isinstance(result, dict) and result.get("status") == "interrupted":
            raise KeyboardInterrupt  # a solve stopped early is not an evaluation
        if isinstance(result, BaseException):
            e = Evaluation(
                tuple(alpha), branch, tuple(th0), float("inf"), False,
                f"error: {type(result).__name__}: {result}", self.manifold.feasible(th0),
            )  # fmt: skip
            self.failures.append(e)
        else:
            fields = dict(result)
            seen = self.worker_events.setdefault(str(fields.get("worker")), [])
            seen += [x for x in fields.pop("kernel_events", ()) if x not in seen]
            free = "theta0" in fields
            pose = np.asarray(fields.pop("theta0", th0), float)
            if free:  # the pose the solve ended at: on the task's start, or projected back, or dropped
                pose = self._on_start(
                    fields,
                    pose,
                    np.asarray(th0, float),
                    f"alpha={np.round(alpha, 6).tolist()}, branch {branch}",
                )
            e = Evaluation(
                tuple(alpha),
                branch,
                tuple(pose.tolist()),
                start_feasible=self.manifold.feasible(pose),
                **fields,
            )
            self.store.add(e)
            self.n_computed += 1
        self.record(i, e, out)
        if self.callback is not None:
            self.callback(e)

    def _on_start(self, fields: dict, pose: np.ndarray, start: np.ndarray, where: str) -> np.ndarray:
        """The pose of a free-initial-pose result, on the task's start (see :data:`START_TOLERANCE`);
        ``fields`` (of :func:`solve_task`) updated to what the controls give from it; an
        :class:`OffStart` noted in :attr:`off_start` when it was off the start.

        A pose that does not project is dropped: the evaluation gets cost inf, status
        ``"off start"``, no controls, and θ(t₀) its ``start`` pose (the pose it was solved from).
        """
        back, dist, why = back_on_start(self.problem, self.manifold, pose)
        if back is None:
            self.off_start.append(OffStart(where, dist, "dropped", why))
            fields |= {"cost": float("inf"), "converged": False, "status": "off start", "v": None}
            fields |= {"feasible": None, "violation": None}
            return start
        if back is pose:
            return pose
        if dist > START_TOLERANCE:
            self.off_start.append(OffStart(where, dist, "projected"))
            fields["converged"] = False  # its controls were optimal (if at all) for another pose
        V = np.asarray(fields["v"], float)
        Q, _, traj = self.problem.model.cost(back, V)
        verdict = judge(self.problem, traj.theta, V, penalized_tolerances(self.problem, Tolerances()))
        fields |= {
            "cost": float(Q) if np.isfinite(Q) else float("inf"),
            "feasible": bool(verdict.feasible),
            "violation": float(min(worst_violation(verdict), 1e300)),
        }
        return back

    def record(self, i: Hashable, e: Evaluation, out: dict) -> None:
        """Keep evaluation ``e`` of job ``i`` in ``out`` and count it on the progress bar (solved,
        reused from the checkpoint, or skipped: every evaluation of the plan is one step)."""
        out[i] = e
        if self.bar is not None:
            self.bar.update(1)
            so_far = self.evaluations + list(out.values())
            self.bar.set_postfix(best=f"{min((x.cost for x in so_far), default=np.inf):.5g}")

    def solve_here(self, args: tuple):
        """:func:`solve_task` in this process; the exception it raised, if it raised."""
        try:
            return solve_task(self.problem, None, self.solver, *args)
        except Exception as err:  # a failed solve is recorded, the search goes on
            return err

    def execute(self, jobs: Mapping[K, tuple], finished: Callable[[K, Any], None]) -> None:
        """Run :func:`solve_task` on ``jobs`` = {key: (theta0, guess_v, options)} on the executor.

        ``finished(key, result)`` is called as each one finishes, with the dict of
        :func:`solve_task` or the exception its solve raised. A worker that dies is reported,
        its job solved here, and the rest run here too. KeyboardInterrupt cancels what has not
        started and propagates.
        """
        if self.executor is None:
            for key, args in jobs.items():
                finished(key, self.solve_here(args))
            return
        send = self.dispatch or Dispatch(self.problem, None, "none", None)
        extra = () if send.package is None else (send.package,)
        futures = {
            self.executor.submit(solve_task, send.problem, self.worker_key, self.solver, *args, *extra): key
            for key, args in jobs.items()
        }
        try:
            for fut in cf.as_completed(futures):
                key = futures[fut]
                try:
                    res = fut.result()
                except BrokenExecutor as err:  # a worker died: retry here, then go on without the pool
                    warnings.warn(
                        f"a stage-2 worker died ({err!r}); solving its job here and running the rest "
                        "of the search serially",
                        stacklevel=4,
                    )
                    self.executor = None
                    self.retried += 1
                    res = self.solve_here(jobs[key])
                except Exception as err:
                    res = err
                finished(key, res)
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
