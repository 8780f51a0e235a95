r"""The default boundary's staged solve: a cycle that closes in positions first, then in rates.

With ``boundary="periodic"`` (the Problem's default) D holds two terms of the cycle's seam,
½ΔθᵀK_fΔθ and ½Δθ̇ᵀK_rΔθ̇. Solved at once from the pseudoinverse motion (v = 0), the rate term
pulls the first iterations towards local minima whose cycle does not close (θ(t_f) ≠ θ(t₀) by a
radian, Q* a hundred times the closed cycle's, and ``converged=True``). :func:`staged` solves
in phases instead, each warm-started from the last, on the same model (and for the direct
method the same NLP: the scales are its parameters, :meth:`DirectNLP.parameters
<redres.solvers.direct.nlp.DirectNLP.parameters>`):

1. ``"positions"`` (no initial guess given): the rate term off (scales (1, 0)), the paper's
   positions-only cycle;
2. ``"cycle"``: the problem itself (scales (1, 1)), from phase 1 (where this does not
   converge, also ``"plain"``: the problem from v = 0, the better of the two kept);
3. ``"polish"`` (only where the verdict's ``periodicity`` or ``rate_periodicity`` check fails):
   both terms ×:data:`POLISH_FACTOR` per round, at most :data:`POLISH_ROUNDS` rounds, until the
   cycle closes within the verdict's tolerances (the finite weights K_f, K_r leave a residual
   gap ∝ 1/K that may exceed them); the result is kept only if it converged and closes.

Measured on 12 random planar 4–6R arms on circles and ellipses (N = 40, CHANGELOG 0.5.0): closed
and converged 2 → 11 against the plain solve, none lost, the same Q* where both closed.

The Solution is the last phase kept (its Q* at the problem's own weights); ``iterations`` and
``solve_time`` are the sums over every phase, ``extras["phases"]`` lists them and
``extras["cycle_scales"]`` gives the scales of the phase returned.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .. import _checks
from ..exceptions import InvalidOptionError
from ..model.problem import Problem
from ..results.solution import Solution

__all__ = ["PHASES", "POLISH_FACTOR", "POLISH_ROUNDS", "cycle_open", "staged", "stages"]

#: ``phases=``: ``"auto"`` (the staged solve of this module where it applies) or ``"one"``.
PHASES = ("auto", "one")
#: The factor by which each polish round raises both cycle weights.
POLISH_FACTOR = 10.0
#: The largest number of polish rounds (weights up to ×1000).
POLISH_ROUNDS = 3

#: A solve of one phase: ``(guess, (s_f, s_r)) -> Solution`` (guess None: v = 0).
PhaseSolve = Callable[[Any, tuple[float, float]], Solution]


def stages(problem: Problem, phases: str, applies: bool = True) -> bool:
    """Whether a solve of ``problem`` runs in stages: ``phases="auto"``, ``boundary="periodic"``
    and ``applies`` (the solver's own condition, e.g. the penalty closure).

    Raises:
        InvalidOptionError: An unknown ``phases``.
    """
    _checks.choice("phases", phases, PHASES, InvalidOptionError)
    return phases == "auto" and problem.closes_rates and applies


def cycle_open(sol: Solution) -> bool:
    """Whether the verdict's ``periodicity`` or ``rate_periodicity`` check fails."""
    ver = sol.verdict
    return any(not ver[name].passed for name in ("periodicity", "rate_periodicity") if name in ver)


def _rank(sol: Solution) -> tuple[bool, bool, float]:
    """Converged first, then a closed cycle, then the lower Q*."""
    return (not sol.converged, cycle_open(sol), float(sol.cost))


def _record(name: str, scales: tuple[float, float], sol: Solution) -> dict[str, Any]:
    ver = sol.verdict
    seam = {name: float(ver[name].value) for name in ("periodicity", "rate_periodicity") if name in ver}
    return {
        "phase": name,
        "cycle_scales": [float(s) for s in scales],
        "cost": float(sol.cost),
        "converged": bool(sol.converged),
        "status": sol.status,
        "iterations": int(sol.iterations),
        "solve_time": float(sol.solve_time),
    } | seam


def staged(solve: PhaseSolve, initial_guess=None) -> Solution:
    """The staged solve (module docstring) by the solver's ``solve`` of one phase.

    Args:
        solve: ``solve(guess, (s_f, s_r))``: the Solution of the problem with the cycle's terms of
            D scaled by (s_f, s_r), from ``guess`` (None, a Solution, or node controls); its
            ``cost`` at the problem's own weights.
        initial_guess: The user's guess; given, phase 1 is skipped.

    Returns:
        The Solution of the last phase kept, with ``iterations`` and ``solve_time`` summed over
        every phase, ``extras["phases"]`` (per phase its name, scales, Q*, convergence, status,
        iterations, seconds and seam gaps), ``extras["cycle_scales"]`` and the message telling
        what was done.
    """
    records: list[dict[str, Any]] = []
    guess = initial_guess
    first = None
    if guess is None:
        first = solve(None, (1.0, 0.0))
        records.append(_record("positions", (1.0, 0.0), first))
        guess = first if first.converged else None  # a failed phase 1 is no better than v = 0
    sol = solve(guess, (1.0, 1.0))
    records.append(_record("cycle", (1.0, 1.0), sol))
    if guess is not None and initial_guess is None and not sol.converged:  # phase 1 led astray
        plain = solve(None, (1.0, 1.0))
        records.append(_record("plain", (1.0, 1.0), plain))
        if _rank(plain) < _rank(sol):
            sol = plain
    kept, scales = sol, (1.0, 1.0)
    polish = sol
    k = 1.0
    for _ in range(POLISH_ROUNDS if sol.converged and cycle_open(sol) else 0):
        k *= POLISH_FACTOR
        polish = solve(polish, (k, k))
        records.append(_record("polish", (k, k), polish))
        if not polish.converged:
            break
        if not cycle_open(polish):
            kept, scales = polish, (k, k)
            break
    kept.iterations = sum(r["iterations"] for r in records)
    kept.solve_time = sum(r["solve_time"] for r in records)
    kept.extras |= {"phases": records, "cycle_scales": [float(s) for s in scales]}
    kept.message = f"{kept.message}; {_message(records, scales)}"
    return kept


def _message(records: list[dict[str, Any]], scales: tuple[float, float]) -> str:
    """What the staged solve did, for the Solution's message."""
    it = {r["phase"]: 0 for r in records}
    it.setdefault("cycle", 0)
    for r in records:
        it[r["phase"]] += r["iterations"]
    parts = []
    if "positions" in it:
        first, then = it["positions"], it["cycle"]
        parts.append(f"the cycle closed in positions first ({first} iterations), then in rates ({then})")
        if "plain" in it:
            parts.append(f"that did not converge: the problem from v = 0 too ({it['plain']} iterations)")
    else:
        parts.append("from the initial guess, the whole cycle")
    if "polish" in it:
        if scales[0] > 1:
            parts.append(
                f"closed within the verdict's tolerances with K_f, K_r x{scales[0]:g} "
                f"({it['polish']} iterations; Q* at the problem's weights)"
            )
        else:
            parts.append(
                f"raising K_f, K_r did not close it ({it['polish']} iterations): the cycle stays open"
            )
    return "staged solve: " + ", ".join(parts)
