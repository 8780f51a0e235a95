"""Stage 2 on a one-dimensional manifold (n − m = 1): every component walked with warm starts."""

from __future__ import annotations

import numpy as np

from ....exceptions import InvalidOptionError, PoseError
from ..checkpoint import Evaluation
from ..refine import refine
from ..resolution import half_lattice
from . import Method

__all__ = ["DEFAULT_SWEEP", "SWEEP_REFINE", "SWEEP_REFINE_WITHIN", "local_minima", "refine_minima"]

#: Default number of stage-1 solves of a sweep (spread over the feasible length of every component).
DEFAULT_SWEEP = 16
#: Local minima of a sweep refined by the free-initial-pose solve (in parallel on the executor):
#: at most this many, and only those within this relative margin of the best cost.
SWEEP_REFINE = 3
SWEEP_REFINE_WITHIN = 0.1


def run(runner, manifold, count: int, rng, plan) -> None:
    """Walk every branch of a one-dimensional manifold (n − m = 1), warm-starting along each curve.

    The ``count`` stage-1 solves are split across the branches by length: their
    :meth:`~redres.SelfMotionManifold.feasible_length` (with ``skip_infeasible``; else the length
    where poses exist), so that a component with no feasible pose costs no solve. The spacing is
    h = (total length) / count and each branch gets max(1, round(L / h)) equally spaced α (at
    most ``count`` on a branch with no feasible pose), α = 0 among them; the unreachable and the
    infeasible ones are recorded first, without a solve. Every run of consecutive solvable α is
    then walked from its middle outwards in both directions: batch 0 holds the middle α of every
    run (cold starts), batch j the α j steps to either side of it, so each solve warm-starts from
    its neighbour's solution (the runner warm-starts from the nearest α of earlier batches) while
    two walks per run, on every component at once, keep the executor busy. About ``count``
    stage-1 solves in all.
    """
    skip = runner.skip_infeasible
    lengths = [np.diff(manifold.alpha_range(b))[0] for b in manifold.branches]
    usable = [manifold.feasible_length(b, limits=skip) for b in manifold.branches]
    h = (sum(usable) or sum(lengths)) / count  # nothing feasible: every start is recorded, none solved
    levels: list[list[tuple[np.ndarray, int]]] = []
    skipped = []
    for b, use in zip(manifold.branches, usable, strict=True):
        lo, hi = manifold.alpha_range(b)
        k = max(1, round((hi - lo) / h))
        k = k if use > 0 else min(k, count)  # a branch with no feasible pose: checked, not solved
        alphas = lo + (hi - lo) * np.arange(k) / k
        ok = []
        for a in alphas:
            try:
                ok.append(not skip or manifold.feasible(manifold.theta(a, b)))
            except PoseError:
                ok.append(False)
        skipped += [(np.array([alphas[i]]), b) for i in range(k) if not ok[i]]
        for walk in _runs(ok):
            mid = len(walk) // 2
            for j in range(max(mid, len(walk) - mid - 1) + 1):
                if len(levels) <= j:
                    levels.append([])
                side = [mid + j] + ([mid - j] if j > 0 else [])
                levels[j] += [(np.array([alphas[walk[i]]]), b) for i in side if 0 <= i < len(walk)]
    if skipped:
        runner.run(skipped)
    for batch in levels:
        runner.run(batch)


def _runs(ok: list[bool]) -> list[list[int]]:
    """The runs of consecutive True indices of a cyclic list, each in order along the cycle."""
    k = len(ok)
    if all(ok):
        return [list(range(k))]
    first = next((i for i in range(k) if not ok[i]), 0)
    runs, cur = [], []
    for j in range(1, k + 1):
        i = (first + j) % k
        if ok[i]:
            cur.append(i)
        elif cur:
            runs.append(cur)
            cur = []
    return runs + ([cur] if cur else [])


def local_minima(evaluations: list[Evaluation]) -> list[Evaluation]:
    """The solved evaluations no worse than their neighbours along α on their branch (cyclic), best first."""
    out = []
    for b in sorted({e.branch for e in evaluations}):
        row = sorted((e for e in evaluations if e.branch == b), key=lambda e: e.alpha)
        for i, e in enumerate(row):
            if not np.isfinite(e.cost) or e.v is None:
                continue
            if e.cost <= row[i - 1].cost and e.cost <= row[(i + 1) % len(row)].cost:
                out.append(e)
    return sorted(out, key=lambda e: (not e.converged, e.cost))


def refine_minima(runner, best_evaluation: Evaluation, best):
    """The sweep's refinement: its best local minima refined (in parallel), the best kept.

    Only the :data:`SWEEP_REFINE` best minima within :data:`SWEEP_REFINE_WITHIN` of the best cost
    are refined: a basin that much worse is not won back by moving the pose within it. A
    refinement wins when it converged, costs no more than ``best`` and succeeds (or ``best`` did
    not succeed either): a successful best is never traded for one that is not (e.g. a rate limit
    exceeded). Returns None when none wins.

    Raises:
        KeyboardInterrupt: Interrupted.
    """
    minima = local_minima(runner.evaluations)
    limit = (1 + SWEEP_REFINE_WITHIN) * min((e.cost for e in minima), default=np.inf)
    picks = [e for e in minima if e.cost <= limit][:SWEEP_REFINE]
    if not picks:
        return None
    found = refine(runner, picks)
    best_ok = best.success
    better = [s for s in found if s.converged and s.cost <= best.cost and (s.success or not best_ok)]
    return min(better, key=lambda s: s.cost) if better else None


def check(manifold, spec) -> None:
    """The sweep walks curves: n − m = 1 only."""
    if manifold.dim != 1:
        raise InvalidOptionError(
            f"method='sweep' walks the curves of a one-dimensional manifold (n - m = 1); this one has "
            f"n - m = {manifold.dim}: use 'multistart', 'cma', 'ep' or 'grid'"
        )


METHOD = Method(
    "sweep",
    run,
    counts="evaluations",
    default=lambda manifold: DEFAULT_SWEEP,
    solves=lambda count, branches, dim: count,
    check=check,
    refinement=refine_minima,
    resolution=half_lattice,
    rank=3,
)
