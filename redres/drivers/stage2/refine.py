"""Refinement of stage 2's best initial poses: a free-initial-pose solve, or descent along Γ.

A solver that optimizes θ(t₀) itself (``SolverSpec.free_initial_pose``, the direct method) refines
a pose by one free-initial-pose solve warm-started from the evaluation's motion; the others by
steps along Γ against the costate gradient dQ*_min/dθ(t₀) (:func:`~redres.initial_pose_gradient`),
each step a stage-1 solve.
"""

from __future__ import annotations

import numpy as np

from ...exceptions import FileFormatError, PoseError
from ...model.problem import Problem
from ...results.solution import Solution
from ...results.solution_file import COST_TOLERANCE
from ...solvers.indirect import initial_pose_gradient
from .checkpoint import Evaluation
from .manifold import SelfMotionManifold
from .runner import START_TOLERANCE, OffStart, Runner, back_on_start

__all__ = ["descend_along_manifold", "refine", "refine_best", "solution_of", "verified"]


def solution_of(problem: Problem, e: Evaluation, solver: str, message: str) -> Solution:
    """The Solution of an evaluation: its controls integrated from its θ(t₀)."""
    return Solution.from_controls(
        problem,
        np.asarray(e.v),
        theta0=np.asarray(e.theta0),
        converged=e.converged,
        status=e.status,
        message=message,
        solver=solver,
        iterations=e.iterations,
        solve_time=e.solve_time,
    )


def verified(runner: Runner, e: Evaluation) -> Solution:
    """The Solution of a search's best evaluation ``e``, integrated from its stored controls.

    An evaluation read from the checkpoint file must cost what its controls give from its θ(t₀)
    (relative :data:`~redres.results.solution_file.COST_TOLERANCE`); a search always records
    that integration, so a line that disagrees was edited.

    Raises:
        FileFormatError: ``e`` is a line of the checkpoint whose cost its controls do not give.
    """
    sol = solution_of(runner.problem, e, runner.solver, "best evaluation of the search")
    line = runner.store.lines.get(e.key)  # None: solved in this search
    if line is not None and not abs(sol.cost - e.cost) <= COST_TOLERANCE * abs(sol.cost):
        raise FileFormatError(
            f"{runner.store.path}: line {line} records Q* = {e.cost:.10g} for alpha = {list(e.alpha)}, "
            f"branch {e.branch}, but its controls give {sol.cost:.10g} from its θ(t₀): the line was edited "
            "or written by another version of redres; start a new checkpoint file"
        )
    return sol


def refine(runner: Runner, picks: list[Evaluation], max_iter: int | str | None = "search") -> list[Solution]:
    """Refine the initial pose of each evaluation of ``picks`` (in parallel on the runner's
    executor where the solver optimizes the pose itself), each free-pose solve limited to
    ``max_iter`` iterations (as :meth:`Runner.solve_options`).

    Returns:
        The refined Solutions (those whose refinement raised are left out, and those whose pose
        ended off the task's start and does not project back onto it: noted in
        ``runner.off_start``).

    Raises:
        KeyboardInterrupt: Interrupted (nothing refined is returned).
    """
    problem, spec = runner.problem, runner.spec
    if not spec.free_initial_pose:
        guesses = [solution_of(problem, e, spec.name, "an evaluation of the search") for e in picks]
        return [descend_along_manifold(problem, runner.manifold, spec, g) for g in guesses]
    found: dict[int, Solution] = {}
    options = runner.solve_options(max_iter, free_initial_pose=True)

    def finished(i, res):
        if isinstance(res, dict) and res.get("status") == "interrupted":
            raise KeyboardInterrupt
        if isinstance(res, dict):
            e = picks[i]
            where = f"refinement of alpha={np.round(e.alpha, 6).tolist()}, branch {e.branch}"
            pose, dist, why = back_on_start(problem, runner.manifold, res["theta0"])
            if pose is None:  # a pose off the task's start that does not project: dropped
                runner.off_start.append(OffStart(where, dist, "dropped", why))
                return
            off = dist > START_TOLERANCE
            if off:
                runner.off_start.append(OffStart(where, dist, "projected"))
            found[i] = Solution.from_controls(
                problem,
                np.asarray(res["v"]),
                theta0=pose,
                converged=res["status"] == "converged" and not off,
                status=res["status"],
                message=f"free-initial-pose refinement of alpha = {list(e.alpha)}, branch {e.branch}",
                solver=spec.name,
                formulation="penalty:free-pose",
                iterations=res["iterations"],
                solve_time=res["solve_time"],
            )

    runner.execute(
        {i: (np.asarray(e.theta0), np.asarray(e.v), options) for i, e in enumerate(picks)}, finished
    )
    return [found[i] for i in sorted(found)]


def refine_best(runner: Runner, best_evaluation: Evaluation, best: Solution) -> Solution | None:
    """The default refinement of a method: the best evaluation's pose refined (no iteration cap of
    a search solve), kept when it converged and costs no more than ``best``; else None.

    Raises:
        KeyboardInterrupt: Interrupted.
    """
    found = refine(runner, [best_evaluation], max_iter=None)
    if found and found[0].converged and found[0].cost <= best.cost:
        return found[0]
    return None


def descend_along_manifold(
    pb: Problem, manifold: SelfMotionManifold, spec, guess: Solution, steps: int = 20
) -> Solution:
    """Descend Q*_min along Γ with the costate gradient (:func:`~redres.initial_pose_gradient`),
    each trial pose solved by the registered solver ``spec`` (warm-started)."""
    sol = spec(pb, theta0=guess.theta[0], initial_guess=spec.guess(guess))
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
            trial = spec(pb, theta0=th, initial_guess=spec.guess(sol))
            if trial.cost < sol.cost:
                sol, step = trial, step * 1.5
                break
            step /= 2
        else:
            break
    return sol
