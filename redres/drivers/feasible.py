r"""A motion that keeps every limit: penalties raised by continuation, then hard constraints.

:func:`solve_feasible` keeps the paper's penalty formulation and raises the weights of the
violated groups (φ, K_t, K_f and K_r for the cycle) by warm-started continuation — the exterior
penalty method — until the :class:`~redres.Verdict` holds. Where raising the weights stops
helping (the violations stall, or the rounds run out), it solves the problem with the limits as
inequalities (the NLP backend's own inequality handling: a solver whose spec declares
``hard_constraints``, ``constraints="hard"``, the cycle closed exactly), warm-started from the
best round. It returns the best motion it found, ranked
by :func:`rank`: a feasible one before any infeasible one, feasible ones by their cost Q* at the
problem's own weights, infeasible ones by their worst violation (in multiples of its tolerance).
It says that a limit cannot be met only after the hard problem failed too, naming the checks the
hard solve could not meet, by how much and where.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from typing import Any, Literal

import numpy as np

from .. import _checks
from ..exceptions import InvalidOptionError, PoseError
from ..model.problem import Problem
from ..model.world.screening import pair_clearances, pair_rows
from ..results.measurement import measure
from ..results.solution import Solution
from ..results.verdict import Tolerances, Verdict, rank, worst_violation
from ..solvers.registry import COMMON_OPTIONS, DEFAULT_SOLVER, HARD_OPTIONS, SolverSpec, get_solver

__all__ = ["STALL_RATIO", "START_WEIGHT", "solve_feasible"]

#: The weight a violated group starts from when its weights are all 0 (the penalty off): the
#: default of :class:`~redres.Problem`.
START_WEIGHT = 100.0
#: A violation that falls by less than this factor over a round, twice in a row while its
#: weight rises, is taken for a limit the penalties do not reach (the exterior penalty's violation
#: falls like a power of the weight when the constraints can be met).
STALL_RATIO = 0.5
#: A round whose worst violation exceeds the round before's by more than this share got worse (a
#: smaller rise is a stall, which :data:`STALL_RATIO` judges over three rounds).
WORSENED_RATIO = 1.1
#: The checks no penalty weight acts on (the grid or the task, not the weights, decide them).
UNWEIGHTED = ("tracking", "orientation")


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
    for ob, pairs in zip(problem.obstacles, problem.obstacle_pairs, strict=True):
        mask = np.zeros(len(names), bool)
        mask[k : k + len(pairs)] = True  # every pair of the obstacle
        out[ob.name] = ("state_penalty_weights", mask)
        k += len(pairs)
    if problem.velocity_limits is not None:
        out["velocity_limits"] = ("velocity_penalty_weights", np.ones(2 * n, bool))
    if problem.acceleration_limits is not None:
        out["acceleration_limits"] = ("acceleration_penalty_weights", np.ones(2 * n, bool))
    if problem.closes_positions:
        out["periodicity"] = ("periodic_weights", np.ones(n, bool))
    if problem.closes_rates:
        out["rate_periodicity"] = ("rate_periodic_weights", np.ones(n, bool))
    return out


def penalized_tolerances(problem: Problem, tolerances: Tolerances | Mapping[str, float] | None) -> Tolerances:
    """``tolerances`` with the checks that ``problem`` does not penalize switched off (inf): joint
    limits, obstacles, rates, the cycle's positions or rates whose weights are all 0. A search
    ranks and finishes by these: a limit the problem leaves unpenalized is reported by the
    verdict, not enforced."""
    tol = Tolerances.of(tolerances)
    kind = {"joint_limits": "joint_limits", "velocity_limits": "velocity_limits"}
    kind |= {"acceleration_limits": "acceleration_limits"}
    kind |= {"periodicity": "periodicity", "rate_periodicity": "rate_periodicity"}
    kind |= {ob.name: "obstacles" for ob in problem.obstacles}
    asked: dict[str, bool] = {}
    for name, (fld, mask) in _groups(problem).items():
        k = kind[name]
        asked[k] = asked.get(k, False) or bool(np.any(np.asarray(getattr(problem, fld))[mask] > 0))
    return replace(tol, **{k: math.inf for k, on in asked.items() if not on})


def _raise(problem: Problem, failed: list[str], factor: float, groups) -> dict[str, np.ndarray]:
    """The raised weight arrays (only the fields that change)."""
    new: dict[str, np.ndarray] = {}
    for name in failed:
        fld, mask = groups[name]
        w = new.get(fld, np.array(getattr(problem, fld), float)).copy()
        w[mask] = START_WEIGHT if np.all(w[mask] == 0) else w[mask] * factor
        new[fld] = w
    return new


def _record(k: int, problem: Problem, pb: Problem, start, sol: Solution, how: str) -> dict[str, Any]:
    """One round of ``extras["continuation"]``."""
    ver = sol.verdict
    return {
        "round": k,
        "how": how,
        "state_penalty_weights": pb.state_penalty_weights.tolist(),
        "velocity_penalty_weights": pb.velocity_penalty_weights.tolist(),
        "periodic_weights": pb.periodic_weights.tolist(),
        "rate_periodic_weights": pb.rate_periodic_weights.tolist(),
        "acceleration_penalty_weights": pb.acceleration_penalty_weights.tolist(),
        "cost": float(sol.cost),
        "cost_at_start_weights": float(sol.cost if pb is problem else problem.model.cost(start, sol.v).value),
        "cost_terms": dict(sol.cost_terms),
        "violations": ver.values(),
        "worst_violation": worst_violation(ver),
        "failed": [c.name for c in ver.failed],
        "converged": bool(sol.converged),
        "status": sol.status,
        "iterations": int(sol.iterations),
        "solve_time": float(sol.solve_time),
        "build_time": float(sol.build_time),
    }


def _worsened(rounds: list[dict]) -> bool:
    """Whether the last round did not converge, or violates more than the one before although its
    weights rose: raising them further only makes the problem stiffer."""
    last, before = rounds[-1], rounds[-2]
    return not last["converged"] or last["worst_violation"] > WORSENED_RATIO * before["worst_violation"]


def _stalled(rounds: list[dict], fixable: list[str]) -> bool:
    """Whether every fixable failed check fell by less than STALL_RATIO in each of the last two rounds."""
    if len(rounds) < 3:
        return False
    last = rounds[-3:]
    return all(
        all(f in r["failed"] for r in last)
        and last[2]["violations"][f] > STALL_RATIO * last[1]["violations"][f]
        and last[1]["violations"][f] > STALL_RATIO * last[0]["violations"][f]
        for f in fixable
    )


def solve_feasible(
    problem: Problem,
    solver: str = DEFAULT_SOLVER,
    *,
    theta0=None,
    tolerances: Tolerances | Mapping[str, float] | None = None,
    max_rounds: int = 4,
    factor: float = 10.0,
    initial_guess=None,
    hard: bool = True,
    **options,
) -> Solution:
    r"""The best motion from θ(t₀) that keeps every limit: penalties raised, then hard constraints.

    Round 1 solves ``problem`` as it is. After each round whose :class:`~redres.Verdict` fails,
    the weights acting on each failed check are multiplied by ``factor`` — φᵢ of the violated
    joint limits (all 2n rows) or obstacle, K_t (all 2n rows) for the joint rates, K_f and K_r
    for the cycle (a group whose weights are 0 starts at :data:`START_WEIGHT`) — and the next
    round solves ``problem.replace(...)`` with them, warm-started from the last motion. The
    continuation stops when the verdict holds, when only checks no weight acts on fail
    (``tracking``, ``orientation``: refine N or change the task), when every failed check's
    violation has fallen by less than :data:`STALL_RATIO` in each of the last two rounds
    (stalled), or after ``max_rounds`` rounds. Then, unless feasible, with ``hard`` the limits
    are imposed as inequalities at the verdict's instants and the cycle closed exactly
    (``constraints="hard"``, ``closure="exact"``: the solver itself where its spec declares
    ``hard_constraints``, else the registry's default solver), warm-started from the best round.

    Args:
        problem: The problem, with its starting weights.
        solver: A registered solver's name (:mod:`redres.solvers`) for the continuation (its
            spec's driver options, e.g. the indirect ``variant="lbfgs"``, unless given); default
            :data:`~redres.solvers.registry.DEFAULT_SOLVER`.
        theta0: The initial pose θ(t₀) [rad], shape (n,); default ``problem.theta0``.
        tolerances: :class:`~redres.Tolerances` (or a dict) of the verdict.
        max_rounds: The largest number of continuation rounds, >= 1.
        factor: The factor > 1 by which a violated group's weights rise per round.
        initial_guess: Controls (or a Solution) to start round 1 from.
        hard: Fall back on hard constraints when the continuation ends infeasible.
        **options: Passed to the solver each round (e.g. ``max_iter``, ``backend``,
            ``solver_options``, ``variant``); not ``constraints``. Those the hard solve's solver
            takes too reach it (``max_iter``, the backend and its options, ...), but the ones it
            sets itself (the pose, guess, constraints, closure, instants, compiled).

    Returns:
        The best :class:`~redres.Solution` found (:func:`rank`), never a round worse than the
        best one. A continuation round's Solution carries that round's problem (its weights) and
        its Q* at them; the hard one the problem itself. ``extras["continuation"]`` lists every
        round (the hard one last, ``how="hard"``) with its weights, ``cost``,
        ``cost_at_start_weights`` (Q* of its motion at ``problem``'s weights), ``violations``,
        ``worst_violation``, ``failed``, ``converged``, ``status``, ``iterations`` and times;
        ``extras["continuation_stop"]`` says why the continuation stopped (``feasible``,
        ``unfixable``, ``stalled``, ``worsened``, ``max_rounds``); ``extras["feasible_by"]`` how the motion
        was made feasible (``"penalties"``, ``"hard"``, or None); ``extras["cost_at_start_weights"]``
        its Q* at ``problem``'s weights. ``iterations``, ``solve_time`` and ``build_time`` are
        the sums over every round. The message ends with what happened.

    Raises:
        InvalidOptionError: An unknown solver, a bad ``max_rounds`` or ``factor``, an option
            the solver does not take, or ``constraints`` among the options (all before any solve).
        PoseError: θ(t₀), not free, is off the task's start or puts the robot into an obstacle
            deeper than ``tolerances.obstacles`` (no motion from it can keep clear), before any solve.
    """
    spec = get_solver(solver)
    if "periodic" in options:  # the name of closure= before 0.5
        options |= _checks.renamed(
            "solve_feasible", {"periodic": options.pop("periodic")}, {"periodic": "closure"}
        )
    max_rounds = _checks.integer("max_rounds", max_rounds, 1, InvalidOptionError)
    factor = _checks.positive("factor", factor, InvalidOptionError)
    if factor <= 1:
        raise InvalidOptionError(f"factor must be > 1 (the weights must rise), got {factor!r}")
    if "constraints" in options:
        raise InvalidOptionError(
            "solve_feasible keeps the penalty formulation in its rounds and falls back on hard "
            "constraints itself: no constraints= option (use solve_direct(problem, constraints='hard'))"
        )
    spec.check_options(options, "solve_feasible")
    tol = Tolerances.of(tolerances)
    start = problem.start_pose(theta0)
    if not options.get("free_initial_pose"):
        _refuse_a_start_in_an_obstacle(problem, start, tol)
    sols, rounds, stop = _continuation(problem, spec, start, tol, max_rounds, factor, initial_guess, options)
    best = min(range(len(sols)), key=lambda i: rank(sols[i].verdict, rounds[i]["cost_at_start_weights"]))
    hard_spec = hard_solver(spec)
    if hard and not sols[best].feasible and stop != "unfixable" and hard_spec is not None:
        hsol = _hard(problem, sols[best].problem, start, tol, sols[best], hard_spec, options)
        sols.append(hsol)
        rounds.append(_record(len(rounds) + 1, problem, problem, start, hsol, "hard"))
        if rank(hsol.verdict, rounds[-1]["cost_at_start_weights"]) < rank(
            sols[best].verdict, rounds[best]["cost_at_start_weights"]
        ):
            best = len(sols) - 1
    sol = sols[best]
    feasible_by = None if not sol.feasible else ("hard" if rounds[best]["how"] == "hard" else "penalties")
    sol.extras |= {
        "continuation": rounds,
        "continuation_stop": stop,
        "feasible_by": feasible_by,
        "cost_at_start_weights": rounds[best]["cost_at_start_weights"],
    }
    sol.iterations = sum(r["iterations"] for r in rounds)
    sol.solve_time = sum(r["solve_time"] for r in rounds)
    sol.build_time = sum(r["build_time"] for r in rounds)
    sol.message = f"{sol.message}; {_message(stop, rounds, best, sol.verdict, factor, hard)}"
    return sol


def _refuse_a_start_in_an_obstacle(problem: Problem, start: np.ndarray, tol: Tolerances) -> None:
    """Raise PoseError when θ(t₀) puts the robot into an obstacle deeper than the verdict's
    tolerance: the pose at t₀ is fixed, so no round and no hard solve can make such a motion
    feasible (they took minutes to say so)."""
    depth = -pair_clearances(problem, start[None, :])
    if depth.size == 0 or float(depth.max()) <= tol.obstacles:
        return
    k = int(np.argmax(depth))
    i, pair = pair_rows(problem)[k]
    name = problem.obstacles[i].name
    where = name if len(problem.obstacle_pairs[i]) == 1 else f"{name} ({pair})"
    raise PoseError(
        f"solve_feasible: theta0 puts the robot {depth[k]:.4g} into {where} at t0 = {problem.t0:g} s "
        f"(tolerance {tol.obstacles:g}): the pose at t0 is fixed, so no motion from it keeps clear; "
        "start from a pose clear of it (rr.start_pose(problem)) or pass free_initial_pose=True",
        float(depth[k]),
        tol.obstacles,
    )


def _continuation(problem, spec, start, tol, max_rounds, factor, guess, options):
    """The penalty rounds: their Solutions, records and why they stopped."""
    sols: list[Solution] = []
    rounds: list[dict[str, Any]] = []
    pb, stop = problem, "max_rounds"
    exact_cycle = options.get("closure") == "exact"
    for k in range(max_rounds):
        sol = spec(pb, theta0=start, initial_guess=spec.guess(guess), tolerances=tol, **options)
        sols.append(sol)
        rounds.append(_record(k + 1, problem, pb, start, sol, "penalties"))
        failed = rounds[-1]["failed"]
        if not failed:
            return sols, rounds, "feasible"
        groups = _groups(pb)
        if exact_cycle:  # the cycle is an equality already
            groups.pop("periodicity", None)
            groups.pop("rate_periodicity", None)
        fixable = [f for f in failed if f in groups]
        if not fixable:
            return sols, rounds, "unfixable"
        if _stalled(rounds, fixable):
            return sols, rounds, "stalled"
        if len(rounds) > 1 and _worsened(rounds):
            return sols, rounds, "worsened"
        if k < max_rounds - 1:
            pb, guess = pb.replace(**_raise(pb, fixable, factor, groups)), sol
    return sols, rounds, stop


def hard_solver(spec: SolverSpec) -> SolverSpec | None:
    """The solver of the hard-constraint fallback after a continuation with ``spec``: ``spec``
    itself where it declares ``hard_constraints``, else the registry's default solver where that
    does; None when neither can."""
    if spec.hard_constraints:
        return spec
    default = get_solver(DEFAULT_SOLVER)
    return default if default.hard_constraints else None


#: The options of the hard solve that :func:`_hard` sets itself (not passed on from the rounds').
_HARD_SETS = (*COMMON_OPTIONS, *HARD_OPTIONS, "compiled", "free_initial_pose")


def _hard(
    problem: Problem, pb: Problem, start, tol: Tolerances, guess: Solution, spec: SolverSpec, options: dict
) -> Solution:
    """The limits as inequalities by the solver ``spec``, warm-started from ``guess`` (a round of
    ``pb``'s weights).

    The limits are imposed where the motion comes near them (:func:`near_limits`), the cycle kept
    by ``pb``'s raised periodic weights; instants the solution still violates are added and the
    problem solved again (at most :data:`HARD_PASSES` times); a cycle that stays open while every
    other check holds is then closed exactly.
    """
    passed: dict[str, Any] = {"max_iter": options.get("max_iter", HARD_MAX_ITER)} | {
        k: v for k, v in options.items() if spec.takes(k) and k not in _HARD_SETS
    }
    if spec.compiled_kernels:
        passed["compiled"] = False  # the hard NLP runs on CasADi's derivatives anyway: no cache
    instants = near_limits(problem, guess)
    closure: Literal["penalty", "exact"] = "penalty"
    sol = guess
    for _ in range(HARD_PASSES):
        sol = spec.solve(
            pb,
            theta0=start,
            constraints="hard",
            closure=closure,
            initial_guess=spec.guess(sol),
            tolerances=tol,
            hard_instants=instants,
            **passed,
        )
        if not sol.converged:  # the backend found no motion that meets these limits: another pass will not
            break
        failed = {c.name for c in sol.verdict.failed}
        more = near_limits(problem, sol, failing_only=True) - instants
        if more:
            instants |= more
        elif (  # the cycle alone is open: close it exactly (with other checks failing it cannot help)
            failed
            and failed <= {"periodicity", "rate_periodicity"}
            and closure == "penalty"
            and problem.closes_positions
        ):
            closure = "exact"
        else:
            break
    return sol


#: The iteration limit of each hard-constraint solve (unless ``max_iter`` is given): where no
#: motion meets the limits an interior-point backend may otherwise spend its 1000 iterations in
#: restoration.
HARD_MAX_ITER = 300
#: Solves of the hard fallback: the first at the instants near the limits, then (while IPOPT
#: converges) with the instants that were still violated added, or the cycle closed exactly.
HARD_PASSES = 3
#: An instant is constrained in the hard fallback where the motion comes within this share of the
#: joint ranges (positions), of the rate limits, or of the obstacle scale (penetration) of a limit.
NEAR = 0.05


def near_limits(problem: Problem, sol: Solution, failing_only: bool = False) -> set[int]:
    """The verdict instants (indices k·S + j, the final node left out) where ``sol`` comes within
    :data:`NEAR` of a joint, rate or obstacle limit (or violates one, ``failing_only``), with
    their neighbours; at least one."""
    m = measure(problem, sol.theta, sol.v)
    tol = sol.tolerances
    close = np.zeros(m.t.size, bool)
    groups: list[tuple[np.ndarray | None, Any, float]] = [
        (m.joint, problem.joint_limits, tol.joint_limits),
        (m.rate, problem.velocity_limits, tol.velocity_limits),
    ]
    groups.append((m.acceleration, problem.acceleration_limits, tol.acceleration_limits))
    for values, bounds, tolerance in groups:
        if bounds is None or values is None:
            continue
        lo, hi = bounds
        span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)[:, None]
        margin = tolerance if failing_only else NEAR * span
        with np.errstate(invalid="ignore"):
            close |= np.any((values > hi[:, None] - margin) | (values < lo[:, None] + margin), axis=0)
    if m.depth.size:
        margin = tol.obstacles if failing_only else -NEAR * problem.obstacle_scale
        close |= np.any(m.depth > margin, axis=0)
    idx = np.flatnonzero(close[:-1])
    near = set(idx.tolist()) | set((idx + 1).tolist()) | set((idx - 1).tolist())
    total = problem.N * problem.samples_per_interval
    out = {i for i in near if 0 <= i < total}
    return out or ({0} if not failing_only else set())


def _message(stop: str, rounds: list[dict], best: int, ver: Verdict, factor: float, hard: bool) -> str:
    k = sum(r["how"] == "penalties" for r in rounds)
    failed = "; ".join(str(c) for c in ver.failed)
    coarse = [c.name for c in ver.failed if c.at_nodes <= c.tolerance and c.name not in ("periodicity",)]
    grid = (
        f" ({', '.join(coarse)} within tolerance at the nodes, violated only between them: the grid is "
        "too coarse for the first-order hold there, refine N)"
        if coarse
        else ""
    )
    which = f"round {best + 1}" if rounds[best]["how"] == "penalties" else "the hard-constraint solve"
    if ver.feasible and rounds[best]["how"] == "penalties":
        return f"feasible: the verdict holds after {best + 1} round(s) of continuation"
    if ver.feasible:
        return f"feasible: the verdict holds with the limits as hard constraints (after {k} round(s), {stop})"
    if stop == "unfixable":
        return (
            f"after {k} round(s) only checks that no penalty weight acts on fail ({failed}): refine N "
            f"or change the task{grid}"
        )
    penalties = (
        f"the violations stopped falling while their weights rose by {factor:g}x per round"
        if stop == "stalled"
        else "a round violated more than the one before although its weights rose"
        if stop == "worsened"
        else f"max_rounds = {k} reached"
    )
    if not hard:
        return f"{penalties}; not feasible ({failed}){grid}; hard=False: no hard-constraint solve"
    h = rounds[-1]
    return (
        f"{penalties}; then the limits as hard constraints could not be met either ({h['status']}, "
        f"failed: {', '.join(h['failed']) or 'none'}): no motion of this grid meets these "
        f"together from this initial pose; the least violating motion ({which}): {failed}{grid}"
    )
