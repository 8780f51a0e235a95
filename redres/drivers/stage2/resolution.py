"""Whether a search's evaluations resolve its answer: the same search at half its count.

A search samples Γ(x(t₀)) with a finite count; a count too small for the cost's landscape can
miss the basin of the global optimum and nothing in its best would say so. The check here is a
coarse-to-fine test read from the evaluations the search made (no further solve): the search at
half its count is a subset of them, and the answer is *resolved* when that subset would have led
to the same basin:

- a lattice (``sweep``, ``grid``): the subset is every other α on each branch (every other index
  in each dimension); its best point, descended over the full lattice (to the lowest neighbour
  while one is lower), must end in the best point's basin — or at a point within
  :data:`RESOLVED_WITHIN` of its cost;
- a sequence (``multistart``, ``cma``, ``ep``): the subset is the first half of the evaluations,
  in the order asked (the farthest-point spread set's first half is the spread set of half the
  count; an evolution's first generations); its best must be within :data:`RESOLVED_WITHIN` of
  the best of all.

A search that is not resolved warns :class:`~redres.SparseSearchWarning` with the count to use;
:attr:`SearchResult.resolution <redres.SearchResult.resolution>` holds the numbers.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass

import numpy as np

from ...exceptions import SparseSearchWarning
from .checkpoint import Evaluation

__all__ = ["RESOLVED_WITHIN", "Resolution", "half_lattice", "half_sequence", "warn_if_sparse"]

#: Relative margin of cost within which the half search's best counts as the same answer (0.5 %).
RESOLVED_WITHIN = 5e-3


@dataclass(frozen=True)
class Resolution:
    """The coarse-to-fine check of a search (see the module docstring).

    Attributes:
        resolved: Whether the search at half its count leads to the same basin.
        count: The count the search ran with (its ``grid_points``, ``evaluations``, ``starts``).
        cost: The best penalized Q* among the evaluations.
        half_cost: Where the half search leads: the penalized Q* of the basin its best point
            descends to (a lattice) or its best (a sequence); inf when it solved nothing.
        basin: Evaluations in the best point's basin on the lattice (those that descend to it),
            or those within :data:`RESOLVED_WITHIN` of the best cost in a sequence.
    """

    resolved: bool
    count: int
    cost: float
    half_cost: float
    basin: int

    def __str__(self) -> str:
        if self.resolved:
            return f"resolved: half the count ({self.count // 2}) leads to the same answer"
        gap = (
            "solves no pose"
            if not np.isfinite(self.half_cost)
            else f"leads to Q* = {self.half_cost:.8g}, {100 * (self.half_cost / self.cost - 1):.2g} % dearer"
        )
        return (
            f"not resolved: its best evaluation has Q* = {self.cost:.8g} (a basin of "
            f"{self.basin}); the same search at half its count ({self.count} → {self.count // 2}) {gap}"
        )


def _solved(evaluations: list[Evaluation]) -> list[Evaluation]:
    finite = [e for e in evaluations if np.isfinite(e.cost)]
    converged = [e for e in finite if e.converged]
    return converged or finite


def _same(cost: float, best: float) -> bool:
    return cost <= best + RESOLVED_WITHIN * abs(best)


def half_sequence(evaluations: list[Evaluation], count: int, manifold) -> Resolution | None:
    """The check of a search whose evaluations come in sequence (see the module docstring)."""
    done = _solved(evaluations)
    if not done or len(evaluations) < 2:
        return None
    best = min(e.cost for e in done)
    first = set(map(id, evaluations[: len(evaluations) // 2]))
    half = min((e.cost for e in done if id(e) in first), default=np.inf)
    basin = sum(_same(e.cost, best) for e in done)
    return Resolution(_same(half, best), count, best, half, basin)


def half_lattice(evaluations: list[Evaluation], count: int, manifold) -> Resolution | None:
    """The check of a search on the lattice of :meth:`SelfMotionManifold.grid
    <redres.SelfMotionManifold.grid>` or a sweep's (see the module docstring)."""
    done = _solved(evaluations)
    if not done or len(evaluations) < 2:
        return None
    solved = set(map(id, done))
    cost: dict[tuple, float] = {}
    size: dict[int, int] = {}
    for b in {e.branch for e in evaluations}:
        on = [e for e in evaluations if e.branch == b]
        lo, hi = manifold.alpha_range(b)
        size[b] = k = _points(np.array([e.alpha for e in on], float), hi - lo)
        for e in on:
            idx = tuple(int(i) % k for i in np.rint((np.asarray(e.alpha) - lo) / (hi - lo) * k))
            node = (b, *idx)
            cost[node] = e.cost if id(e) in solved else np.inf

    def descend(node: tuple) -> tuple:
        while True:
            b, idx = node[0], node[1:]
            k = size[b]
            steps = [
                (b, *idx[:d], (idx[d] + s) % k, *idx[d + 1 :])
                for d, s in itertools.product(range(len(idx)), (-1, 1))
            ]
            low = min(steps, key=lambda p: cost.get(p, np.inf), default=node)
            if cost.get(low, np.inf) >= cost[node]:
                return node
            node = low

    top = min((p for p in cost if np.isfinite(cost[p])), key=lambda p: cost[p])
    even = [p for p in cost if np.isfinite(cost[p]) and all(i % 2 == 0 for i in p[1:])]
    half = descend(min(even, key=lambda p: cost[p])) if even else None
    half_cost = cost[half] if half is not None else np.inf
    basin = sum(descend(p) == top for p in cost if np.isfinite(cost[p]))
    return Resolution(half == top or _same(half_cost, cost[top]), count, cost[top], half_cost, basin)


def _points(alphas: np.ndarray, period: float) -> int:
    """The lattice's points per dimension on one branch, from the spacing of its α (M, dim): the
    period over the smallest gap between distinct coordinates (1 when there is none)."""
    gaps = [np.diff(np.unique(np.round(a, 12))) for a in alphas.T]
    smallest = min((g.min() for g in gaps if g.size), default=period)
    return max(1, round(period / smallest))


def warn_if_sparse(resolution: Resolution | None, method: str, counts: str, stacklevel: int) -> None:
    """Warn :class:`~redres.SparseSearchWarning` when a search's count does not resolve it."""
    if resolution is None or resolution.resolved:
        return
    warnings.warn(
        f"stage 2 ({method}) is {resolution}: a denser search may find a better initial pose; "
        f"use {counts}={2 * resolution.count} or more",
        SparseSearchWarning,
        stacklevel=stacklevel + 1,
    )
