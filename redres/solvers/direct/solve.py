""":func:`solve_direct`: the direct method's solve, registered as the solver ``"direct"``."""

from __future__ import annotations

import contextlib
import dataclasses
import time
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ... import _checks
from ...exceptions import InvalidOptionError
from ...model.problem import Problem
from ...results.singular import warn_degenerate_basis
from ...results.solution import Solution, guess_controls
from ...results.verdict import Tolerances
from .. import kernels, screening
from ..cycle import staged, stages
from ..ipopt_call import call_nlpsol
from ..registry import SolverSpec, register_solver
from .backends import DEFAULT_BACKEND, get_backend
from .nlp import DirectNLP, build_direct
from .watch import Runaway

__all__ = ["HARD_BUDGET_FACTOR", "HARD_MIN_SECONDS", "hard_time_budget", "solve_direct"]

#: The least wall-time budget [s] of a ``constraints="hard"`` solve with IPOPT.
HARD_MIN_SECONDS = 60.0
#: The budget's multiple of the problem's estimate of 10 IPOPT iterations
#: (:meth:`~redres.Problem.resource_estimate`): a hard solve's iterations cost up to ~30× the
#: estimate's (measured on the paper's arm, where an infeasible task ran 154 iterations in 60 s).
HARD_BUDGET_FACTOR = 50.0


def hard_time_budget(problem: Problem) -> float:
    """The default wall-time budget [s] of a hard-constrained IPOPT solve (its ``max_wall_time``):
    ``max(HARD_MIN_SECONDS, HARD_BUDGET_FACTOR × problem.resource_estimate()["solve_time"])``.
    On an infeasible task IPOPT's restoration phase can run for many minutes; at the budget the
    solve stops and its Solution (and a warning) name the limits that could not be met."""
    return max(HARD_MIN_SECONDS, HARD_BUDGET_FACTOR * problem.resource_estimate()["solve_time"])


def _budgeted(
    problem: Problem, backend: str, solver_options, ipopt_options
) -> tuple[dict | None, dict | None]:
    """The options with the hard solve's ``max_wall_time`` added (IPOPT, when not given)."""
    if backend != "ipopt":
        return solver_options, ipopt_options
    given = ipopt_options if ipopt_options is not None else solver_options
    if isinstance(given, dict) and "max_wall_time" in given:
        return solver_options, ipopt_options
    if given is not None and not isinstance(given, dict):
        return solver_options, ipopt_options  # refused by the build, by name
    budget = {"max_wall_time": hard_time_budget(problem)}
    if ipopt_options is not None:
        return solver_options, {**ipopt_options, **budget}
    return {**(solver_options or {}), **budget}, ipopt_options


def solve_direct(
    problem: Problem,
    *,
    theta0=None,
    constraints: Literal["penalty", "hard"] = "penalty",
    closure: Literal["penalty", "exact"] = "penalty",
    free_initial_pose: bool = False,
    initial_guess: Solution | np.ndarray | None = None,
    max_iter: int | None = None,
    backend: str = DEFAULT_BACKEND,
    solver_options: dict | None = None,
    ipopt_options: dict | None = None,
    expand: bool = False,
    compiled: bool | None = None,
    threads: int | None = None,
    tolerances: Tolerances | dict | None = None,
    hard_instants=None,
    pairs: Literal["screened", "all"] = "screened",
    screen_margin: float | None = None,
    phases: Literal["auto", "one"] = "auto",
    **renamed,
) -> Solution:
    """Solve the problem by multiple shooting with an NLP backend (IPOPT by default).

    Args:
        problem: The problem.
        theta0: The initial pose θ(t₀) [rad], shape (n,) (projected onto Γ(x(t₀))); default
            ``problem.theta0``. The model and the NLP are reused for any start pose.
        constraints: ``"penalty"`` (the same Q* as the indirect method) or ``"hard"``
            (see :func:`~redres.build_direct`). A hard solve with IPOPT stops at its wall-time
            budget (:func:`hard_time_budget`, unless ``max_wall_time`` is given), with a warning;
            one that gives up on the constraints names in its message the limits not met.
        closure: ``"penalty"`` or ``"exact"`` (θ(t_f) = θ(t₀) as an equality); ``periodic=`` is its
            deprecated name.
        free_initial_pose: Optimize θ(t₀) on the self-motion manifold, starting at ``theta0``.
        initial_guess: A Solution on the same grid, or node controls V of shape (N+1, n − m),
            to start from (with ``free_initial_pose`` a Solution's θ and θ_{n+1} too); by default
            the pseudoinverse motion (v = 0).
        max_iter: The backend's iteration limit (over its options); default 1000.
        backend: The NLP backend: ``"ipopt"`` (default) or ``"fatrop"``
            (:mod:`redres.solvers.direct.backends`).
        solver_options: The backend's options over its defaults (e.g. ``{"print_level": 5}``).
        ipopt_options: IPOPT's options, as ``solver_options`` of the ``ipopt`` backend.
        expand: Expand the NLP to SX.
        compiled: Use the compiled interval kernels: ``None`` if cached, ``True`` compiling them
            first if needed, ``False`` never (see :func:`~redres.build_direct`).
        threads: Threads evaluating the intervals' step and its derivatives (see
            :func:`~redres.build_direct`).
        tolerances: The :class:`~redres.Tolerances` (or a dict of some) that the Solution's
            verdict judges by; default 1e-3 in every unit (see :mod:`redres.results.verdict`).
        hard_instants: The instants of ``constraints="hard"`` (see :func:`~redres.build_direct`).
        pairs: ``"screened"`` (the default): the NLP holds only the obstacle and self-collision
            pairs that the initial motion comes within ``screen_margin`` of, and those its answer
            comes near are added back and the NLP solved again (:mod:`redres.solvers.screening`);
            the Solution is on the whole problem (its cost and verdict count every pair).
            ``"all"``: every pair in the NLP.
        screen_margin: The margin of ``pairs="screened"`` [length units]; default 5 % of the
            robot's reach (0.055 m on the Panda).
        phases: ``"auto"`` (default): for ``boundary="periodic"`` with ``closure="penalty"`` the
            staged solve of :mod:`redres.solvers.cycle` on the same NLP: without an initial guess
            the cycle closed in positions first (the rate term off), then the problem itself
            from there, then, if the verdict finds the cycle open, K_f and K_r raised ×10 per
            round (at most ×1000) until it closes. ``"one"``: one solve of the problem as given.

    Returns:
        A :class:`~redres.Solution` whose ``cost`` is Q* of the problem (eq. 14), recomputed by
        integrating the optimal controls from the optimal θ(t₀); ``extras["objective"]`` is
        the NLP's own objective, ``extras["kernels"]`` whether the compiled kernels evaluated
        it, ``extras["backend"]`` the backend. A solve that the backend does not finish returns
        ``converged=False`` with the backend's status in ``solver_status``; it does not raise.
        A staged solve returns its last phase kept, ``iterations`` and ``solve_time`` summed over
        the phases, ``extras["phases"]`` and ``extras["cycle_scales"]`` (the scales of the
        phase returned; ``extras["objective"]`` is at those scales). A solve from a guess that
        ran away (:mod:`redres.solvers.direct.watch`) and was retried from the path-following
        motion counts both runs in ``iterations`` and ``solve_time``; ``extras["retried"]`` says
        where and why the first stopped, and its iterations and seconds.

    Raises:
        KeyboardInterrupt: Ctrl-C during the solve (the backend stops early; that solve is not
            returned). Threads may call this on one shared problem at once.
    """
    if renamed:
        closure = _checks.renamed("solve_direct", renamed, {"periodic": "closure"}).get("closure", closure)
    tolerances = Tolerances.of(tolerances)
    if max_iter is not None:
        max_iter = _checks.integer("max_iter", max_iter, 0, InvalidOptionError)
    kernels.restore_model(problem, compiled)  # a cached entry's model, before anything builds one
    start = problem.start_pose(theta0)
    if screening.screens(problem, pairs):  # each screened solve warns below, on the same kinematics
        v_guess = None if initial_guess is None else guess_controls(initial_guess, problem)
        options: dict[str, Any] = {
            "constraints": constraints,
            "closure": closure,
            "free_initial_pose": free_initial_pose,
            "max_iter": max_iter,
            "backend": backend,
            "solver_options": solver_options,
            "ipopt_options": ipopt_options,
            "expand": expand,
            "compiled": compiled,
            "threads": threads,
            "tolerances": tolerances,
            "hard_instants": hard_instants,
            "phases": phases,
        }
        margin = screening.screen_margin(problem, screen_margin)
        return screening.screened_solve(problem, solve_direct, start, v_guess, margin, **options)
    warn_degenerate_basis(problem, start, problem.t0)  # before a solve that may stall there
    if constraints == "hard":
        solver_options, ipopt_options = _budgeted(problem, backend, solver_options, ipopt_options)
    t0 = time.perf_counter()
    nlp = build_direct(
        problem,
        constraints,
        closure,
        free_initial_pose,
        ipopt_options,
        expand,
        compiled,
        threads,
        hard_instants,
        backend=backend,
        solver_options=solver_options,
        max_iter=max_iter,
    )
    build_time = time.perf_counter() - t0  # ~0 when the model and this NLP were built before
    run = _Run(problem, nlp, start, free_initial_pose)
    formulation = constraints + (":free-pose" if free_initial_pose else "")

    def phase(guess, scales: tuple[float, float]) -> Solution:
        res = run(guess, nlp.parameters(*scales))
        retried: dict[str, Any] = {}
        if res.runaway is not None and guess is not None:  # retried from the path-following motion
            retried = {
                "iteration": res.runaway.iteration,
                "reason": res.runaway.reason,
                "iterations": get_backend(nlp.backend).outcome(res.stats).iterations,
                "seconds": res.time,
            }
            res = run(None, nlp.parameters(*scales))
        outcome = get_backend(nlp.backend).outcome(res.stats)
        if res.runaway is not None:
            outcome = dataclasses.replace(
                outcome,
                status="diverged",
                message=f"the solve was stopped at iteration {res.runaway.iteration}: {res.runaway.reason}",
            )
        TH, _, V = nlp.unpack(res.out["x"])
        solution = Solution.from_controls(
            problem,
            np.array(V).T,
            theta0=np.array(TH[:, 0]).ravel(),
            converged=outcome.status == "converged",
            status=outcome.status,
            solver_status=outcome.raw,
            message=outcome.message,
            solver="direct",
            formulation=formulation,
            iterations=outcome.iterations + retried.get("iterations", 0),  # the run stopped counts
            solve_time=res.time + retried.get("seconds", 0.0),
            build_time=build_time,
            tolerances=tolerances,
            extras={
                "kernels": nlp.kernels,
                "backend": nlp.backend,
                "objective": float(res.out["f"]),
                "t_wall_total": res.stats.get("t_wall_total"),
                "constraint_groups": nlp.constraint_groups,
                "lam_g": np.array(res.out["lam_g"]).ravel(),
                "closure": closure,
            }
            | ({"retried": retried} if retried else {}),
        )
        if constraints == "hard" and outcome.raw in _GAVE_UP:
            _say_what_was_not_met(solution, outcome.raw, res.time)
        return solution

    if stages(problem, phases, nlp.cycle_scales):
        sol = staged(phase, initial_guess)
    else:
        sol = phase(initial_guess, (1.0, 1.0))
    if nlp.compile_after:  # the next solve of this problem (here or in another process) is compiled
        kernels.start_background_compile(problem)
    return sol


@dataclass(frozen=True)
class _Result:
    """One backend call: its outputs, statistics and seconds."""

    out: dict
    stats: dict
    time: float
    runaway: Runaway | None = None


class _Run:
    """The backend's solve of one built NLP from one start pose, from a guess and with parameters."""

    def __init__(self, problem: Problem, nlp: DirectNLP, start: np.ndarray, free_initial_pose: bool):
        self.problem, self.nlp, self.start, self.free = problem, nlp, start, free_initial_pose
        self.bounds = nlp.bounds(start)

    def __call__(self, guess: Solution | np.ndarray | None, p: np.ndarray) -> _Result:
        """Solve from ``guess`` (a Solution or node controls; None: v = 0) with parameters ``p``."""
        problem, nlp, model = self.problem, self.nlp, self.problem.model
        v0 = np.zeros((problem.N + 1, model.redundancy)) if guess is None else guess_controls(guess, problem)
        if self.free and isinstance(guess, Solution):
            th, te = guess.theta, guess.penalty_state
        else:  # the guess's controls from this solve's pose
            th, te, _ = model.rollout(self.start, v0)
        x0 = np.array(nlp.pack(th.T, te[None, :], v0.T)).ravel()
        lbx, ubx = self.bounds
        backend = get_backend(nlp.backend)
        t1 = time.perf_counter()
        # on a memory object of its own (threads may share the NLP); an interrupt raises KeyboardInterrupt
        with contextlib.nullcontext() if backend.thread_safe else backend.lock:
            if nlp.watch is not None:
                nlp.watch.begin()
            out, stats = call_nlpsol(nlp.nlpsol, x0=x0, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg, p=p)
        runaway = nlp.watch.result() if nlp.watch is not None else None
        return _Result(out, stats, time.perf_counter() - t1, runaway)


#: IPOPT's statuses of a hard solve that gave up on the constraints (its budget, infeasibility).
_GAVE_UP = {
    "Maximum_WallTime_Exceeded": "stopped at its time budget",
    "Maximum_CpuTime_Exceeded": "stopped at its CPU time limit",
    "Infeasible_Problem_Detected": "found the constraints locally infeasible",
    "Restoration_Failed": "failed to restore feasibility",
}


def _say_what_was_not_met(solution: Solution, raw: str, seconds: float) -> None:
    """Put in the Solution's message which limits a hard solve could not meet, and warn when it
    stopped at its time budget."""
    failed = solution.verdict.failed
    unmet = "; ".join(str(c) for c in failed) or "every limit is met; the optimality conditions are not"
    solution.message = f"{solution.message}; not met: {unmet}"
    if raw not in ("Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded"):
        return
    budget = (
        " (max_wall_time, by default redres.solvers.direct.solve.hard_time_budget(problem); set "
        "ipopt_options={'max_wall_time': seconds} to change it)"
    )
    warnings.warn(
        f"solve_direct(constraints='hard') {_GAVE_UP[raw]} after {seconds:.3g} s{budget}; not met: {unmet}. "
        "The limits may be infeasible along this task (loosen them, change the task or the start pose, "
        "or solve with constraints='penalty' to see how far they are violated)",
        UserWarning,
        stacklevel=2,
    )


SPEC = register_solver(
    SolverSpec(
        "direct",
        solve_direct,
        options=(
            "constraints",
            "closure",
            "free_initial_pose",
            "backend",
            "solver_options",
            "ipopt_options",
            "expand",
            "compiled",
            "threads",
            "hard_instants",
            "pairs",
            "screen_margin",
            "phases",
        ),
        search_max_iter=300,
        free_initial_pose=True,
        hard_constraints=True,
        compiled_kernels=True,
        kernel_problem=screening.kernel_problem,
        description="multiple shooting with an NLP backend (IPOPT, fatrop)",
    )
)
