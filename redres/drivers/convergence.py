r"""How the discrete optimum converges as the grid is refined: Q*(N), its limit, its order.

With the first-order hold of the controls (:mod:`redres.model`), the optimal discrete cost
Q*(N) approaches the continuous optimum as :math:`Q^*(N) \approx Q_\infty + c\,N^{-p}`.
:func:`convergence_study` solves a problem on a sequence of grids, estimates p and
:math:`Q_\infty` by Richardson extrapolation from the three finest grids, and reports the error
of every grid and the cheapest grid (and its time) within a relative tolerance of the limit: the
answer to "is my N fine enough?".
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .. import _checks
from ..exceptions import InvalidOptionError
from ..model.problem import Problem
from ..results.solution import Solution
from ..solvers.direct import solve_direct

__all__ = ["ConvergenceStudy", "convergence_study", "richardson"]


def richardson(N: Sequence[int], Q: Sequence[float]) -> tuple[float, float]:
    """The limit Q_∞ and order p of Q(N) ≈ Q_∞ + c N^(−p) from three grids refined by one ratio.

    Args:
        N: Three grid sizes N₁ < N₂ < N₃ with N₂/N₁ = N₃/N₂ (e.g. 200, 400, 800).
        Q: The optimal costs on them.

    Returns:
        ``(Q_inf, p)``; ``(Q[-1], nan)`` when the differences do not shrink monotonically (the
        sequence is not yet asymptotic, or already at rounding level).
    """
    (n1, n2, n3), (q1, q2, q3) = N, Q
    ratio = n2 / n1
    if abs(n3 / n2 - ratio) > 1e-9 * ratio:
        raise InvalidOptionError(f"richardson needs grids refined by one ratio, got {tuple(N)}")
    d1, d2 = q1 - q2, q2 - q3
    if d1 == 0 or d2 == 0 or d2 / d1 <= 0 or abs(d2) >= abs(d1):
        return float(q3), float("nan")
    p = float(np.log(d1 / d2) / np.log(ratio))
    return float(q3 - d2 / (ratio**p - 1)), p


@dataclass(frozen=True)
class ConvergenceStudy:
    """Q*(N) on a sequence of grids and what follows from it.

    Attributes:
        N: The grid sizes, increasing.
        cost: Q*(N) of each grid.
        iterations: Solver iterations of each grid.
        seconds: Wall time of each solve, build included [s].
        converged: Whether each solve converged.
        limit: The Richardson estimate of Q* as N → ∞.
        order: The estimated order p (nan when not asymptotic).
        relative_error: |Q*(N) − limit| / |limit| of each grid.
    """

    N: tuple[int, ...]
    cost: tuple[float, ...]
    iterations: tuple[int, ...]
    seconds: tuple[float, ...]
    converged: tuple[bool, ...]
    limit: float
    order: float

    @property
    def relative_error(self) -> np.ndarray:
        return np.abs(np.asarray(self.cost) - self.limit) / abs(self.limit)

    def first_within(self, tolerance: float) -> tuple[int, float] | None:
        """``(N, seconds)`` of the coarsest grid within ``tolerance`` (relative) of the limit."""
        for N, err, sec in zip(self.N, self.relative_error, self.seconds, strict=True):
            if err <= tolerance:
                return N, sec
        return None

    def table(self) -> str:
        """The study as a text table."""
        lines = [f"{'N':>6}  {'Q*':>12}  {'rel. error':>10}  {'it':>4}  {'time s':>7}"]
        for N, q, e, it, sec in zip(
            self.N, self.cost, self.relative_error, self.iterations, self.seconds, strict=True
        ):
            lines.append(f"{N:>6}  {q:>12.7f}  {e:>10.2e}  {it:>4}  {sec:>7.3f}")
        lines.append(f"limit {self.limit:.7f} (Richardson, order p = {self.order:.2f})")
        return "\n".join(lines)

    __str__ = table


def convergence_study(
    problem: Problem,
    Ns: Sequence[int] = (50, 100, 200, 400, 800),
    solve: Callable[[Problem], Solution] | None = None,
) -> ConvergenceStudy:
    """Solve ``problem`` on every grid of ``Ns`` and extrapolate Q* to N → ∞.

    Args:
        problem: The problem; ``problem.replace(N=...)`` makes each grid (same start pose).
        Ns: At least three increasing grid sizes; the last three must be refined by one ratio.
        solve: The solver, ``solve(problem) -> Solution``; default :func:`~redres.solve_direct`.

    Returns:
        A :class:`ConvergenceStudy`.
    """
    Ns = tuple(_checks.integer("N", N, 1, InvalidOptionError) for N in Ns)
    if len(Ns) < 3 or any(b <= a for a, b in itertools.pairwise(Ns)):
        raise InvalidOptionError(f"Ns must be at least three increasing grid sizes, got {Ns}")
    solve = solve or solve_direct
    rows = []
    for N in Ns:
        t = time.perf_counter()
        sol = solve(problem.replace(N=N))
        rows.append((sol.cost, sol.iterations, time.perf_counter() - t, bool(sol.converged)))
    cost, its, secs, conv = (tuple(c) for c in zip(*rows, strict=True))
    limit, order = richardson(Ns[-3:], cost[-3:])
    return ConvergenceStudy(Ns, cost, its, secs, conv, limit, order)
