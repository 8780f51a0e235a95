r"""Constraints held by continuation: the exterior penalty method on the paper's formulation.

:func:`solve_feasible` keeps the paper's penalty formulation and raises the weights of the
violated groups (φ, K_t, and K_f for the cycle) by warm-started continuation until the
:class:`~redres.Verdict` holds, the violations stop falling (no motion meets the limits: the
verdict then says which and by how much) or a round limit is reached.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import _checks
from ..exceptions import InvalidOptionError
from ..model.problem import Problem
from ..results.solution import Solution
from ..results.verdict import Tolerances, Verdict
from ..solvers.registry import get_solver

__all__ = ["STALL_RATIO", "START_WEIGHT", "solve_feasible"]


#: The weight a violated group starts from in :func:`solve_feasible` when its weights are all 0
#: (the penalty off): the default of :class:`~redres.Problem`.
START_WEIGHT = 100.0
#: A violation that falls by less than this factor over a round, twice in a row while its
#: weight rises, is taken for a limit no motion meets (the exterior penalty's violation falls
#: like a power of the weight when the constraints can be met).
STALL_RATIO = 0.5


def _groups(problem: Problem) -> dict[str, tuple[str, np.ndarray]]:
    """``{check name: (problem field, index mask)}``: which weights act on which check."""
    out: dict[str, tuple[str, np.ndarray]] = {}
    names = problem.state_constraint_names
    n, k = problem.n, 0
    if problem.joint_limits is not None:
        mask = np.zeros(len(names), bool)
        mask[: 2 * n] = True
        out["joint_limits"] = ("state_penalty_weights", mask)
        k = 2 * n
    for i, ob in enumerate(problem.obstacles):
        mask = np.zeros(len(names), bool)
        mask[k + i] = True
        out[ob.name] = ("state_penalty_weights", mask)
    if problem.velocity_limits is not None:
        out["velocity_limits"] = ("velocity_penalty_weights", np.ones(2 * n, bool))
    if problem.closes_positions:
        out["periodicity"] = ("periodic_weights", np.ones(n, bool))
    if problem.closes_rates:
        out["rate_periodicity"] = ("rate_periodic_weights", np.ones(n, bool))
    return out


def _raise(problem: Problem, failed: list[str], factor: float, groups) -> dict[str, np.ndarray]:
    """The raised weight arrays (only the fields that change)."""
    new: dict[str, np.ndarray] = {}
    for name in failed:
        fld, mask = groups[name]
        w = new.get(fld, np.array(getattr(problem, fld), float))
        w = w.copy()
        if np.all(w[mask] == 0):
            w[mask] = START_WEIGHT
        else:
            w[mask] = w[mask] * factor
        new[fld] = w
    return new


def _weights(problem: Problem) -> dict[str, list[float]]:
    return {
        "state_penalty_weights": problem.state_penalty_weights.tolist(),
        "velocity_penalty_weights": problem.velocity_penalty_weights.tolist(),
        "periodic_weights": problem.periodic_weights.tolist(),
    }


def solve_feasible(
    problem: Problem,
    solver: str = "direct",
    *,
    theta0=None,
    tolerances: Tolerances | Mapping[str, float] | None = None,
    max_rounds: int = 8,
    factor: float = 10.0,
    initial_guess=None,
    **options,
) -> Solution:
    r"""Solve with the paper's penalties, raising them until the constraints hold (exterior penalty).

    Round 1 solves ``problem`` as it is. After each round whose :class:`Verdict` fails, the
    weights acting on each failed check are multiplied by ``factor`` — φᵢ of the violated joint
    limits (all 2n rows) or obstacle, K_t (all 2n rows) for the joint rates, K_f for the
    periodicity (a group whose weights are 0 starts at :data:`START_WEIGHT`) — and the next
    round solves ``problem.replace(...)`` with them, warm-started from the last motion. It
    stops when

    - the verdict holds (``feasible``);
    - only checks that no weight acts on fail (``tracking``, ``orientation``: the grid is too
      coarse or the task cannot be followed; refine N or change the task);
    - every failed check's violation has fallen by less than :data:`STALL_RATIO` in each of the
      last two rounds although its weights rose: no motion meets those limits together (from
      this θ(t₀)), and the verdict says which and by how much;
    - ``max_rounds`` rounds were solved.

    Each round rebuilds the model (and the NLP) for its weights: a round costs its build too.

    Args:
        problem: The problem, with its starting weights.
        solver: A registered solver's name (:mod:`redres.solvers`): ``"direct"``
            (:func:`~redres.solve_direct`, penalty transcription) or ``"indirect"``
            (:func:`~redres.solve_indirect`, ``method="lbfgs"`` unless given).
        theta0: The initial pose θ(t₀) [rad], shape (n,); default ``problem.theta0``.
        tolerances: :class:`Tolerances` (or a dict) of the verdict; default the defaults.
        max_rounds: The largest number of rounds, >= 1.
        factor: The factor > 1 by which a violated group's weights rise per round.
        initial_guess: Controls (or a Solution) to start round 1 from.
        **options: Passed to the solver each round (e.g. ``ipopt_options``, ``periodic``,
            ``method``, ``max_iter``); not ``constraints`` (the continuation is the penalty form).

    Returns:
        The last round's :class:`~redres.Solution` (its ``problem`` carries the weights reached,
        its ``cost`` is Q* at those weights, its ``verdict`` the final checks; ``iterations``,
        ``solve_time`` and ``build_time`` are the sums over the rounds).
        ``extras["continuation"]`` lists every round as a dict: ``round``, the weights
        (``state_penalty_weights``, ``velocity_penalty_weights``, ``periodic_weights``),
        ``cost`` (Q* at that round's weights), ``cost_at_start_weights`` (Q* of that round's
        motion at ``problem``'s weights), ``cost_terms``, ``violations`` (each check's value),
        ``failed`` (names), ``converged``, ``status``, ``iterations``, ``solve_time``,
        ``build_time``; ``extras["continuation_stop"]`` says why it stopped (``feasible``,
        ``unfixable``, ``stalled`` or ``max_rounds``). The message ends with the same.

    Raises:
        InvalidOptionError: An unknown solver, a bad ``max_rounds`` or ``factor``, an option
            the solver does not take, or ``constraints`` among the options (all before any solve).
    """
    spec = get_solver(solver)
    max_rounds = _checks.integer("max_rounds", max_rounds, 1, InvalidOptionError)
    factor = _checks.positive("factor", factor, InvalidOptionError)
    if factor <= 1:
        raise InvalidOptionError(f"factor must be > 1 (the weights must rise), got {factor!r}")
    if "constraints" in options:
        raise InvalidOptionError(
            "solve_feasible keeps the penalty formulation: no constraints= option (for inequality "
            "constraints use solve_direct(problem, constraints='hard'))"
        )
    spec.check_options(options, "solve_feasible")
    tol = Tolerances.of(tolerances)
    start = problem.start_pose(theta0)
    exact_cycle = options.get("periodic") == "exact"

    def solve(pb: Problem, guess) -> Solution:
        return spec(pb, theta0=start, initial_guess=guess, tolerances=tol, **options)

    rounds: list[dict[str, Any]] = []
    history: dict[str, list[float]] = {}
    pb, guess, stop = problem, initial_guess, "max_rounds"
    for k in range(max_rounds):
        sol = solve(pb, guess)
        ver = sol.verdict
        failed = [c.name for c in ver.failed]
        rounds.append(
            {
                "round": k + 1,
                **_weights(pb),
                "cost": float(sol.cost),
                "cost_at_start_weights": float(problem.model.cost(start, sol.v).value),
                "cost_terms": dict(sol.cost_terms),
                "violations": ver.values(),
                "failed": failed,
                "converged": bool(sol.converged),
                "status": sol.status,
                "iterations": int(sol.iterations),
                "solve_time": float(sol.solve_time),
                "build_time": float(sol.build_time),
            }
        )
        for c in ver.checks:
            history.setdefault(c.name, []).append(c.value)
        if not failed:
            stop = "feasible"
            break
        groups = _groups(pb)
        if exact_cycle:
            groups.pop("periodicity", None)
        fixable = [f for f in failed if f in groups]
        if not fixable:
            stop = "unfixable"
            break
        if k >= 2 and all(
            f in rounds[-2]["failed"]
            and f in rounds[-3]["failed"]
            and history[f][-1] > STALL_RATIO * history[f][-2]
            and history[f][-2] > STALL_RATIO * history[f][-3]
            for f in fixable
        ):
            stop = "stalled"
            break
        if k == max_rounds - 1:
            break
        pb = pb.replace(**_raise(pb, fixable, factor, groups))
        guess = sol
    sol.extras["continuation"] = rounds
    sol.extras["continuation_stop"] = stop
    sol.iterations = sum(r["iterations"] for r in rounds)
    sol.solve_time = sum(r["solve_time"] for r in rounds)
    sol.build_time = sum(r["build_time"] for r in rounds)
    sol.message = f"{sol.message}; continuation: {_stop_message(stop, rounds, ver, factor)}"
    return sol


def _stop_message(stop: str, rounds: list[dict], ver: Verdict, factor: float) -> str:
    k = len(rounds)
    failed = "; ".join(str(c) for c in ver.failed)
    coarse = [c.name for c in ver.failed if c.at_nodes <= c.tolerance]
    grid = (
        f" ({', '.join(coarse)} within tolerance at the nodes, violated only between them: the grid is "
        "too coarse for the first-order hold there, refine N)"
        if coarse
        else ""
    )
    if stop == "feasible":
        return f"the verdict holds after {k} round(s)"
    if stop == "unfixable":
        return (
            f"after {k} round(s) only checks that no penalty weight acts on fail ({failed}): refine N "
            f"or change the task{grid}"
        )
    if stop == "stalled":
        return (
            f"the violations stopped falling while their weights rose by {factor:g}x per round "
            f"({k} rounds): no motion of this grid meets these together from this initial pose: "
            f"{failed}{grid}"
        )
    return f"max_rounds = {k} reached with {failed}{grid}"
