r"""How the discrete optimum converges as the grid is refined: Q*(N), its limit, its order.

With the first-order hold of the controls (:mod:`redres.model`), the optimal discrete cost
Q*(N) approaches the continuous optimum as :math:`Q^*(N) \approx Q_\infty + c\,N^{-p}`.
:func:`convergence_study` solves a problem on a sequence of grids, estimates p and
:math:`Q_\infty` by Richardson extrapolation from the three finest grids, and reports the error
of every grid and the cheapest grid (and its time) within a relative tolerance of the limit: the
answer to "is my N fine enough?".

A study never claims what it did not see: when a solve of the last three grids did not converge,
or their costs are not yet asymptotic, its limit and order are NaN, :attr:`ConvergenceStudy.reason`
says why and :meth:`ConvergenceStudy.first_within` raises :class:`~redres.ConvergenceError`;
an unconverged grid is never the answer of ``first_within``.
"""

from __future__ import annotations

import inspect
import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .. import _checks
from ..exceptions import ConvergenceError, InvalidOptionError
from ..model.problem import Problem
from ..results.solution import Solution
from ..solvers.registry import DEFAULT_SOLVER, get_solver

__all__ = ["ConvergenceStudy", "convergence_study", "richardson"]


def richardson(N: Sequence[int], Q: Sequence[float]) -> tuple[float, float]:
    """The limit Q_∞ and order p of Q(N) ≈ Q_∞ + c N^(−p) from three grids refined by one ratio.

    Args:
        N: Three grid sizes N₁ < N₂ < N₃ with N₂/N₁ = N₃/N₂ (e.g. 200, 400, 800).
        Q: The optimal costs on them.

    Returns:
        ``(Q_inf, p)``; ``(nan, nan)`` when the differences do not shrink monotonically (the
        sequence is not yet asymptotic, or already at rounding level) or a cost is not finite.
    """
    ratio, (q1, q2, q3) = _ratio(N), Q
    d1, d2 = q1 - q2, q2 - q3
    if not np.isfinite([q1, q2, q3]).all() or d1 == 0 or d2 == 0 or d2 / d1 <= 0 or abs(d2) >= abs(d1):
        return float("nan"), float("nan")
    p = float(np.log(d1 / d2) / np.log(ratio))
    return float(q3 - d2 / (ratio**p - 1)), p


def _ratio(N: Sequence[int]) -> float:
    """The one ratio N₂/N₁ = N₃/N₂ of three grids, else InvalidOptionError."""
    n1, n2, n3 = N
    if abs(n3 / n2 - n2 / n1) > 1e-9 * n2 / n1:
        raise InvalidOptionError(f"richardson needs grids refined by one ratio, got {tuple(N)}")
    return n2 / n1


@dataclass(frozen=True)
class ConvergenceStudy:
    """Q*(N) on a sequence of grids and what follows from it.

    Attributes:
        N: The grid sizes, increasing.
        cost: Q*(N) of each grid.
        iterations: Solver iterations of each grid.
        seconds: Wall time of each solve, build included [s].
        converged: Whether each solve converged.
        limit: The Richardson estimate of Q* as N → ∞; NaN when it cannot be made (see ``reason``).
        order: The estimated order p; NaN with the limit.
        status: The solver's status word of each grid (:data:`redres.STATUSES`).
        reason: Why ``limit`` is NaN ("" when it was extrapolated).
        relative_error: |Q*(N) − limit| / |limit| of each grid (NaN without a limit).
    """

    N: tuple[int, ...]
    cost: tuple[float, ...]
    iterations: tuple[int, ...]
    seconds: tuple[float, ...]
    converged: tuple[bool, ...]
    limit: float
    order: float
    status: tuple[str, ...] = ()
    reason: str = ""

    @property
    def relative_error(self) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.abs(np.asarray(self.cost) - self.limit) / abs(self.limit)

    def first_within(self, tolerance: float) -> tuple[int, float] | None:
        """``(N, seconds)`` of the coarsest converged grid within ``tolerance`` (relative) of the
        limit, or None if no converged grid is.

        Raises:
            ConvergenceError: The study has no limit (``reason`` says why).
        """
        if not np.isfinite(self.limit):
            raise ConvergenceError(f"the study has no limit to compare with: {self.reason}")
        rows = zip(self.N, self.relative_error, self.seconds, self.converged, strict=True)
        for N, err, sec, ok in rows:
            if ok and err <= tolerance:
                return N, sec
        return None

    def table(self) -> str:
        """The study as a text table, with each solve's status (``converged``, ``max_iter``...)."""
        status = self.status or tuple("converged" if c else "not converged" for c in self.converged)
        width = max(9, *map(len, status))
        lines = [f"{'N':>6}  {'Q*':>12}  {'rel. error':>10}  {'it':>4}  {'time s':>7}  {'status':<{width}}"]
        rows = zip(self.N, self.cost, self.relative_error, self.iterations, self.seconds, status, strict=True)
        for N, q, e, it, sec, st in rows:
            lines.append(f"{N:>6}  {q:>12.7f}  {e:>10.2e}  {it:>4}  {sec:>7.3f}  {st:<{width}}")
        if np.isfinite(self.limit):
            lines.append(f"limit {self.limit:.7f} (Richardson, order p = {self.order:.2f})")
        else:
            lines.append(f"limit unknown: {self.reason}")
        return "\n".join(line.rstrip() for line in lines)

    __str__ = table


def convergence_study(
    problem: Problem,
    Ns: Sequence[int] = (50, 100, 200, 400, 800),
    solve: Callable[[Problem], Solution] | str | None = None,
) -> ConvergenceStudy:
    """Solve ``problem`` on every grid of ``Ns`` and extrapolate Q* to N → ∞.

    The limit is extrapolated only from converged solves of the last three grids whose cost
    differences shrink monotonically; otherwise ``limit`` and ``order`` are NaN and ``reason``
    says why.

    Args:
        problem: The problem; ``problem.replace(N=...)`` makes each grid (same start pose).
        Ns: At least three increasing grid sizes; the last three must be refined by one ratio.
        solve: The solver: a registered solver's name (:func:`~redres.solvers.solver_names`; its
            driver options included) or a callable ``solve(problem) -> Solution``; default the
            registry's :data:`~redres.solvers.registry.DEFAULT_SOLVER`.

    Returns:
        A :class:`ConvergenceStudy`.

    Raises:
        InvalidOptionError: Bad grids, an unknown solver name, a ``solve`` that is not callable
            with one argument (before any solve), or one that returns no Solution (at once).
    """
    Ns = tuple(_checks.integer("N", N, 1, InvalidOptionError) for N in Ns)
    if len(Ns) < 3 or any(b <= a for a, b in itertools.pairwise(Ns)):
        raise InvalidOptionError(f"Ns must be at least three increasing grid sizes, got {Ns}")
    _ratio(Ns[-3:])  # before any solve
    solve = _solver(problem, solve)
    rows = []
    for N in Ns:
        t = time.perf_counter()
        sol = solve(problem.replace(N=N))
        if not isinstance(sol, Solution):
            raise InvalidOptionError(
                f"solve must return a redres Solution; solve(problem) on N = {N} returned "
                f"{type(sol).__name__} {sol!r:.40}"
            )
        seconds = time.perf_counter() - t
        rows.append((float(sol.cost), sol.iterations, seconds, bool(sol.converged), sol.status))
    cost, its, secs, conv, status = (tuple(c) for c in zip(*rows, strict=True))
    limit, order, reason = _extrapolate(Ns, cost, conv, status)
    return ConvergenceStudy(Ns, cost, its, secs, conv, limit, order, status, reason)


def _solver(problem: Problem, solve) -> Callable[[Problem], Solution]:
    """``solve=`` as a callable of the problem, checked before any solve."""
    if not isinstance(problem, Problem):
        raise InvalidOptionError(f"problem must be a redres Problem, got {type(problem).__name__}")
    if solve is None:
        return get_solver(DEFAULT_SOLVER)
    if isinstance(solve, str):
        return get_solver(solve)  # its driver options (e.g. indirect: method="lbfgs") included
    if not callable(solve):
        raise InvalidOptionError(
            f"solve must be a registered solver's name or a callable solve(problem) -> Solution, "
            f"got {type(solve).__name__}"
        )
    try:
        inspect.signature(solve).bind(problem)
    except TypeError as e:
        raise InvalidOptionError(f"solve must be callable as solve(problem): {e}") from e
    except ValueError:  # no signature to inspect (a builtin): its first call tells
        pass
    return solve


def _extrapolate(Ns, cost, converged, status) -> tuple[float, float, str]:
    """``(limit, order, reason)`` from the last three grids: NaN and the reason when a solve there
    did not converge or the costs are not asymptotic."""
    Ns, cost, grids = Ns[-3:], cost[-3:], zip(Ns[-3:], converged[-3:], status[-3:], strict=True)
    bad = [f"N = {N} ({st})" for N, ok, st in grids if not ok]
    if bad:
        why = (
            f"the solve(s) on {', '.join(bad)} did not converge; Richardson extrapolation needs the "
            "optimal costs of the three finest grids (raise the solver's iteration limit)"
        )
        return float("nan"), float("nan"), why
    limit, order = richardson(Ns, cost)
    if not np.isnan(limit):
        return limit, order, ""
    why = (
        f"Q* on N = {', '.join(map(str, Ns))} changes by {cost[0] - cost[1]:.3g}, then "
        f"{cost[1] - cost[2]:.3g}: the differences do not shrink monotonically, so the grids are not "
        "yet in the asymptotic range (or already at rounding level); add finer grids"
    )
    return limit, order, why
