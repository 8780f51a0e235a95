"""A solve on the pairs a motion comes near (:mod:`redres.model.world.screening`), answered on the
whole problem.

1. The initial motion (the guess's, else the pseudoinverse motion from θ(t₀)) is measured
   against every pair; the pairs within the margin make the screened problem.
2. The screened problem is solved; every pair is measured again on its answer, and the pairs
   that came within half the margin are added back and the screened problem solved again from
   that answer (at most :data:`MAX_ROUNDS` rounds).
3. The Solution is made on the whole problem: its verdict measures every pair; its motion and
   cost are the screened answer's where every pair left out is clear of it by half the margin
   (their penalty is zero there), else integrated again on the whole problem;
   ``extras["screening"]`` says how many pairs the NLP held.

A pair left out is clear of the answer by half the margin, so its penalty and its hard
constraint are inactive there: the answer is a stationary point of the whole problem's NLP too.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from .. import _checks
from ..exceptions import InvalidOptionError, RedresError
from ..model.problem import Problem
from ..model.world.screening import (
    SCREEN_MARGIN_SHARE,
    pair_clearances,
    pair_rows,
    screened_problem,
)
from ..results.solution import Solution

__all__ = ["MAX_ROUNDS", "PAIRS", "kernel_problem", "screen_margin", "screened_solve", "screens"]

#: ``pairs=`` of a solver: ``"screened"`` (the default) or ``"all"``.
PAIRS = ("screened", "all")
#: Most screened solves of one call (each adds back the pairs its answer came near).
MAX_ROUNDS = 4


def screen_margin(problem: Problem, margin: float | None) -> float:
    """The broad phase's margin [length units]: ``margin``, or :data:`SCREEN_MARGIN_SHARE` of the
    robot's reach."""
    if margin is None:
        return SCREEN_MARGIN_SHARE * float(problem.robot.reach)
    try:
        return _checks.scalar("screen_margin", margin, minimum=0.0)
    except RedresError as e:
        raise InvalidOptionError(str(e)) from None


def screens(problem: Problem, pairs: str) -> bool:
    """Whether a solve with ``pairs=`` screens this problem (it has volume pairs to leave out)."""
    _checks.choice("pairs", pairs, PAIRS, InvalidOptionError)
    return pairs == "screened" and len(pair_rows(problem)) > 1


def kernel_problem(problem: Problem, options: Mapping[str, Any]) -> Problem:
    """The problem whose kernels a solve with ``options`` runs on first: without its pairs when
    the solve screens it (most starts of a work cell come near none: one entry serves a search's
    solves), else the problem itself."""
    return _screened(problem, frozenset()) if screens(problem, options.get("pairs", "screened")) else problem


def _screened(problem: Problem, keep: frozenset) -> Problem:
    """:func:`screened_problem`, kept with the problem per pair set (its model and NLP are reused)."""
    return problem.derived(("screened", keep), lambda: screened_problem(problem, set(keep)))


def screened_solve(
    problem: Problem,
    solve: Callable[..., Solution],
    start: np.ndarray,
    v0: np.ndarray | None,
    margin: float,
    **options: Any,
) -> Solution:
    """Solve ``problem`` on the pairs its motions come near (the module docstring's steps).

    Args:
        problem: The whole problem.
        solve: The solver, called as ``solve(screened, theta0=, initial_guess=, pairs="all",
            **options)``.
        start: θ(t₀) [rad], shape (n,), on Γ(x(t₀)).
        v0: The initial node controls, shape (N+1, n − m), or None (the solver's own start:
            v = 0 for the screening).
        margin: The broad phase's margin [length units].
        **options: The solver's other options.

    Returns:
        The Solution on ``problem``, with ``extras["screening"]``: ``pairs`` (kept in the last
        NLP), ``of`` (all), ``rounds``, ``margin``.
    """
    rows = pair_rows(problem)
    bare = _screened(problem, frozenset())
    controls = np.zeros((problem.N + 1, problem.n - problem.m)) if v0 is None else v0
    theta, _, _ = bare.model.rollout(start, controls)
    d = pair_clearances(problem, theta)
    keep = frozenset(r for r, di in zip(rows, d, strict=True) if di < margin)
    guess, pose = v0, start
    total: dict[str, Any] = {"iterations": 0, "solve_time": 0.0, "build_time": 0.0}
    for rounds in range(1, MAX_ROUNDS + 1):
        sub = _screened(problem, keep)
        sol = solve(sub, theta0=pose, initial_guess=guess, pairs="all", **options)
        for k in total:
            total[k] += getattr(sol, k) or 0
        d = pair_clearances(problem, sol.theta)
        near = {r for r, di in zip(rows, d, strict=True) if di < margin / 2 and r not in keep}
        if not near or rounds == MAX_ROUNDS:
            break
        keep |= near
        guess = sol.v
        pose = pose if not options.get("free_initial_pose") else sol.theta[0]
    if sub is problem:
        return sol
    screening = {"pairs": len(keep), "of": len(rows), "rounds": rounds, "margin": margin}
    extras = {**sol.extras, "screening": screening}
    if near:  # the last round left out pairs its answer came near: integrate on the whole problem
        info = {k: getattr(sol, k) for k in _KEPT}
        return Solution.from_controls(problem, sol.v, theta0=sol.theta[0], **info, **total, extras=extras)
    # every pair left out is clear by half the margin: its penalty is zero along the motion, so the
    # screened model's motion and cost are the whole problem's (its model is not built)
    return dataclasses.replace(sol, problem=problem, extras=extras, **total)


#: The fields of the screened solve's Solution that the whole problem's keeps as they are.
_KEPT = ("converged", "status", "solver_status", "message", "solver", "formulation", "tolerances")
