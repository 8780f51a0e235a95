"""The answer of a stage-2 search: the best motion that keeps every limit, and how it was made.

Every evaluation carries the verdict on its motion. The answer is ranked by the verdict first
(:func:`~redres.results.verdict.rank`: a feasible motion before any infeasible one, feasible
ones by their cost Q*, infeasible ones by their worst violation in multiples of its tolerance),
never by the penalized cost alone:

1. the penalized optimum is found as before — the best converged evaluation by Q*, refined as
   its method says (:attr:`Method.refinement <redres.drivers.stage2.methods.Method.refinement>`:
   by default its pose by the free-initial-pose solve or descent along Γ; a sweep refines its
   best few local minima) — and kept as :attr:`SearchResult.penalized`;
2. the search then *finishes*: the :data:`FINISH` best candidates by penalized cost that are
   not feasible (the refined optimum first) are made feasible from their poses by
   :func:`~redres.solve_feasible` (the penalties raised by continuation, then hard constraints
   where they stall), and everything is ranked again.

:attr:`SearchResult.best` is the best of all by that rank, :attr:`SearchResult.best_origin` says
how it was made (``evaluation``, ``refinement``, ``penalties``, ``hard``). When no candidate could
be made feasible, ``best`` is the least violating motion, ``feasible`` is False and
:attr:`SearchResult.unmet` says which limits were not met, by how much and where.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from ..._interrupts import is_interrupt
from ...exceptions import PoseError, SearchError
from ...model.problem import Problem
from ...results.solution import Solution
from ...results.verdict import rank
from ..feasible import penalized_tolerances, solve_feasible
from .checkpoint import Evaluation
from .cluster import worker_summary
from .manifold import SelfMotionManifold
from .methods import Method
from .refine import solution_of, verified
from .resolution import Resolution
from .runner import START_TOLERANCE, OffStart, Runner, back_on_start

__all__ = ["FINISH", "FINISH_ROUNDS", "SearchResult", "answer"]

#: Candidates the search makes feasible when they are not (the best by penalized cost).
FINISH = 3
#: Continuation rounds of each candidate before the hard-constraint fallback.
FINISH_ROUNDS = 3


@dataclass
class SearchResult:
    """What a stage-2 search found.

    Attributes:
        best: The answer: the best motion by the verdict, then by cost (see the module docstring).
        alpha: Its α; branch: its branch; theta0: its θ(t₀) [rad].
        evaluations: Every evaluation, in the order they were asked for.
        best_evaluation: The best evaluation by penalized cost (converged first), before any
            refinement.
        method, solver: How the search ran.
        n_computed: Evaluations solved in this call; n_reused: taken from the checkpoint.
        complete: False when the search was interrupted; ``best`` is then the best so far.
        failures: Evaluations whose solve raised (not checkpointed: a rerun retries them).
        retried: Evaluations whose worker died and that were solved again in this process.
        manifold: The manifold searched.
        best_origin: How ``best`` was made: ``"evaluation"`` (an evaluation as solved),
            ``"refinement"`` (its pose refined), ``"penalties"`` (made feasible by raising the
            penalty weights) or ``"hard"`` (by hard constraints).
        penalized: The penalized optimum: the best converged motion by Q* alone (refined), which
            may break a limit; ``best`` when that is it.
        finished: What the finish did: one dict per candidate made feasible (``theta0``,
            ``from_cost``, ``cost``, ``feasible``, ``feasible_by``, ``message``).
        workers: Per worker (``host:pid``): its solves, how many ran on compiled kernels and how
            many interpreted, their seconds, and what happened to the kernels there
            (:func:`~redres.drivers.stage2.cluster.worker_summary`).
        off_start: The poses this search made off the task's start (a free-initial-pose solve
            stopped mid-way, a refinement, a candidate of the finish), each projected back onto
            Γ(x(t₀)) or dropped (:class:`~redres.drivers.stage2.runner.OffStart`); counted in
            :meth:`summary`. None of them is ever solved from as it was.
        resolution: The coarse-to-fine check of the search's count
            (:class:`~redres.drivers.stage2.resolution.Resolution`: would half the count have
            found the same basin?), or None where it does not apply (an interrupted search, a
            single evaluation, a method without one); a search not resolved warns
            :class:`~redres.SparseSearchWarning`.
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
    penalized: Solution | None = field(default=None, repr=False)
    finished: list[dict] = field(default_factory=list, repr=False)
    workers: dict[str, dict] = field(default_factory=dict, repr=False)
    off_start: list[OffStart] = field(default_factory=list, repr=False)
    resolution: Resolution | None = field(default=None, repr=False)

    @property
    def feasible(self) -> bool:
        """Whether the answer keeps every limit (its verdict holds)."""
        return bool(self.best.feasible)

    @property
    def unmet(self) -> str | None:
        """None when the answer is feasible; else which checks fail, by how much and where."""
        failed = self.best.verdict.failed
        return None if not failed else "; ".join(str(c) for c in failed)

    def __repr__(self) -> str:
        solved = sum(e.iterations > 0 for e in self.evaluations)
        return (
            f"SearchResult(method={self.method!r}, solver={self.solver!r}, Q*={float(self.best.cost):.8g}, "
            f"feasible={self.feasible} ({self.best_origin}), branch={self.branch}, "
            f"alpha={np.round(self.alpha, 6).tolist()}, evaluations={len(self.evaluations)} "
            f"({solved} solved, {self.n_reused} reused), complete={self.complete}, "
            f"failures={len(self.failures)})"
        )

    def summary(self) -> dict:
        """A JSON-able dict of the headline numbers."""
        pen = self.penalized if self.penalized is not None else self.best
        return {
            "method": self.method,
            "solver": self.solver,
            "complete": self.complete,
            "evaluations": len(self.evaluations),
            "computed": self.n_computed,
            "reused": self.n_reused,
            "capped": sum(e.status == "max_iter" for e in self.evaluations),
            "failures": len(self.failures),
            "retried": self.retried,
            "best_alpha": self.alpha.tolist(),
            "best_branch": self.branch,
            "best_theta0": self.theta0.tolist(),
            "best_cost_grid": self.best_evaluation.cost,
            "best_cost": float(self.best.cost),
            "feasible": self.feasible,
            "best_origin": self.best_origin,
            "unmet": self.unmet,
            "penalized_cost": float(pen.cost),
            "penalized_feasible": bool(pen.feasible),
            "off_start": {k: sum(o.outcome == k for o in self.off_start) for k in ("projected", "dropped")},
            "resolved": None if self.resolution is None else self.resolution.resolved,
        }


def answer(
    runner: Runner, method: Method, count: int, complete: bool, refine: bool, finish: bool
) -> SearchResult:
    """The search's result from its evaluations: the penalized optimum (refined by the method's
    :attr:`~redres.drivers.stage2.methods.Method.refinement` when ``refine``), then the finish
    (``finish``); its :attr:`~SearchResult.resolution` by the method's check at ``count``."""
    result = _penalized(runner, method.name, complete)
    if complete and method.resolution is not None:
        result = replace(result, resolution=method.resolution(runner.evaluations, count, runner.manifold))
    if refine and method.refinement is not None and result.complete:  # none after an interrupt
        try:
            better = method.refinement(runner, result.best_evaluation, result.best)
        except (KeyboardInterrupt, SystemError) as err:
            if not is_interrupt(err):
                raise
            warnings.warn(
                "stage-2 refinement interrupted; returning the best evaluation unrefined", stacklevel=3
            )
            result = replace(result, complete=False)
        else:
            if better is not None:
                result = _with_best(result, better, "refinement")
    result = replace(result, penalized=result.best)
    if finish and result.complete:
        result = _finish(runner, result)
    else:
        result = _best_judged(runner, result)
    return replace(result, off_start=list(runner.off_start))


def _penalized(runner: Runner, method: str, complete: bool) -> SearchResult:
    """The best evaluation by penalized cost (converged first)."""
    done = [e for e in runner.evaluations if np.isfinite(e.cost)]
    if not done and not complete:
        raise KeyboardInterrupt  # interrupted before anything finished: nothing to return
    if not done:
        dropped = [o for o in runner.off_start if o.outcome == "dropped"]
        why = (
            f"; {len(dropped)} solve(s) ended off the task's start and did not project back onto it "
            f"({dropped[0].where}: {dropped[0].reason})"
            if dropped
            else ""
        )
        raise SearchError(
            f"stage 2 found no initial pose it could solve from ({len(runner.evaluations)} evaluations: "
            f"{', '.join(sorted({e.status for e in runner.evaluations})) or 'none'}){why}"
        )
    best_e = min(done, key=lambda e: (not e.converged, e.cost))
    best = verified(runner, best_e)  # a checkpoint's line is integrated again before it wins
    return _with_best(
        SearchResult(
            best=best,
            alpha=np.zeros(0),
            branch=0,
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
            workers=worker_summary(runner.evaluations, runner.worker_events),
        ),
        best,
        "evaluation",
    )


def _with_best(result: SearchResult, best: Solution, origin: str) -> SearchResult:
    alpha, branch = result.manifold.coordinates(best.theta[0])
    return replace(
        result, best=best, alpha=alpha, branch=branch, theta0=best.theta[0].copy(), best_origin=origin
    )


def _key(problem: Problem, sol: Solution) -> tuple[bool, float, int, float]:
    """:func:`rank` of a motion by the limits ``problem`` penalizes, its Q* at ``problem``'s weights."""
    cost = sol.cost if sol.problem is problem else problem.model.cost(sol.theta[0], sol.v).value
    return rank(sol.check(penalized_tolerances(problem, sol.tolerances)), cost)


def _best_judged(runner: Runner, result: SearchResult) -> SearchResult:
    """The best by the verdict among the penalized best and the feasible evaluations."""
    problem = runner.problem
    best = result.best
    feasible = [e for e in result.evaluations if e.feasible and e.converged and np.isfinite(e.cost)]
    if feasible and _key(problem, best)[0]:
        sol = verified(runner, min(feasible, key=lambda e: e.cost))  # its verdict is judged again
        if _key(problem, sol) < _key(problem, best):
            return _with_best(result, sol, "evaluation")
    return result


def _on_problem(problem: Problem, made: Solution) -> Solution:
    """A motion of a round of :func:`~redres.solve_feasible` (raised weights) on the problem posed."""
    return Solution.from_controls(
        problem,
        made.v,
        theta0=made.theta[0],
        converged=made.converged,
        status=made.status,
        solver_status=made.solver_status,
        message=made.message,
        solver=made.solver,
        formulation=made.formulation,
        iterations=made.iterations,
        solve_time=made.solve_time,
        build_time=made.build_time,
        tolerances=made.tolerances,
        extras=made.extras,
    )


def _picks(problem: Problem, runner: Runner, result: SearchResult) -> list[Solution]:
    """Up to :data:`FINISH` distinct candidates to make feasible: by penalized cost, the refined
    optimum first, those not feasible and cheaper than the best feasible motion."""
    bar = result.best.cost if not _key(problem, result.best)[0] else np.inf
    pool = [result.penalized] if result.penalized is not None else []
    pool += [
        solution_of(problem, e, runner.solver, "a candidate of the search")
        for e in sorted(result.evaluations, key=lambda e: e.cost)
        if e.converged and e.feasible is False and np.isfinite(e.cost)
    ]
    picks: list[Solution] = []
    for sol in pool:
        if len(picks) == FINISH or sol.cost >= bar:
            break
        if _key(problem, sol)[0] and all(np.linalg.norm(sol.theta[0] - p.theta[0]) > 1e-6 for p in picks):
            picks.append(sol)
    return picks


def _finish(runner: Runner, result: SearchResult) -> SearchResult:
    """Make the best few infeasible candidates feasible and rank everything again.

    First by raising the penalties (:func:`~redres.solve_feasible` without its hard fallback,
    :data:`FINISH_ROUNDS` rounds) from each candidate; only when none became feasible, by hard
    constraints as well: the candidates by penalized cost, cheapest first, until the next one's
    penalized cost (a lower bound of what it costs kept feasible) is no less than the best feasible
    motion made. The limits the problem does not penalize are
    not enforced (:func:`~redres.drivers.feasible.penalized_tolerances`).
    """
    problem = runner.problem
    result = _best_judged(runner, result)
    best, origin, finished = result.best, result.best_origin, []
    options = runner.solve_options()
    made_all: list[Solution] = []

    def attempt(sol: Solution, hard: bool, rounds: int) -> Solution | None:
        nonlocal best, origin
        tol = penalized_tolerances(problem, sol.tolerances)
        where = f"finish from Q* = {sol.cost:.8g}"
        pose, dist, why = back_on_start(problem, runner.manifold, sol.theta[0])
        if pose is not None and dist > START_TOLERANCE:
            runner.off_start.append(OffStart(where, dist, "projected"))
        try:
            if pose is None:
                raise PoseError(
                    f"its pose is {dist:.4g} off the task's start and {why}", dist, START_TOLERANCE
                )
            made = solve_feasible(
                problem, runner.solver, theta0=pose, initial_guess=sol, tolerances=tol,
                max_rounds=rounds, hard=hard, **options,
            )  # fmt: skip
        except PoseError as err:  # a candidate the search made: dropped and reported, never raised
            runner.off_start.append(OffStart(where, dist, "dropped", str(err)))
            finished.append(
                {"theta0": sol.theta[0].tolist(), "from_cost": float(sol.cost), "cost": float("inf"),
                 "feasible": False, "feasible_by": None, "message": f"dropped: {err}"}
            )  # fmt: skip
            return None
        made_all.append(made)
        finished.append(
            {
                "theta0": sol.theta[0].tolist(),
                "from_cost": float(sol.cost),
                "cost": float(made.extras["cost_at_start_weights"]),
                "feasible": bool(made.feasible),
                "feasible_by": made.extras["feasible_by"],
                "message": made.message,
            }
        )
        on = _on_problem(problem, made)
        on.tolerances = sol.tolerances
        if _key(problem, on) < _key(problem, best):
            best, origin = on, made.extras["feasible_by"] or "penalties"
        return made

    try:
        tried = []
        for sol in _picks(problem, runner, result):
            made = attempt(sol, hard=False, rounds=FINISH_ROUNDS)
            if made is not None:
                tried.append((sol, made))
        if made_all and not any(m.feasible for m in made_all):  # the penalties stalled: hard constraints
            # by penalized cost, the cheapest first (not the least violating: a candidate 0.3 %
            # dearer but less violating once won), until a candidate's penalized cost, a lower
            # bound of its feasible cost, is no better than the best feasible motion made
            for sol, made in sorted(tried, key=lambda p: p[0].cost):
                if _key(problem, best)[0] is False and sol.cost >= best.cost:
                    break
                attempt(_on_problem(problem, made), hard=True, rounds=1)
    except (KeyboardInterrupt, SystemError) as err:
        if not is_interrupt(err):
            raise
        warnings.warn("stage-2 finish interrupted; returning the best motion so far", stacklevel=4)
        result = replace(result, complete=False)
    return replace(_with_best(result, best, origin), finished=finished)
