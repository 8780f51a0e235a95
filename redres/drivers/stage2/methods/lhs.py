"""Stage 2 by a Latin hypercube over the manifold's coordinates: space-filling starts of any count.

The grid needs points^(n − m) solves; a Latin hypercube places any number of them so that each
coordinate's range is cut into that many strata and every stratum holds exactly one point (McKay,
Beckman and Conover, 1979), on every branch. Nothing adapts to the costs found: it is the
non-adaptive sampler of a budget, the baseline of EP and CMA-ES.
"""

from __future__ import annotations

import numpy as np

from . import Method

__all__ = ["DEFAULT_SAMPLES", "latin_hypercube"]

#: Default number of stage-1 solves (over all branches).
DEFAULT_SAMPLES = 48


def latin_hypercube(count: int, dim: int, lo: float, hi: float, rng: np.random.Generator) -> np.ndarray:
    """``count`` points in [lo, hi)^dim, one in every stratum of every coordinate, shape (count, dim)."""
    strata = np.stack([rng.permutation(count) for _ in range(dim)], axis=1)
    return lo + (hi - lo) * (strata + rng.random((count, dim))) / count


def run(runner, manifold, count: int, rng: np.random.Generator, plan) -> None:
    """A Latin hypercube of ``count`` points split over the branches (the first ones one more when
    it does not divide), evaluated in batches of ``runner.batch_size`` in the order drawn (each
    warm-starts from the nearest α of the earlier batches)."""
    branches = manifold.branches
    cands: list[tuple[np.ndarray, int]] = []
    for i, b in enumerate(branches):
        k = count // len(branches) + (i < count % len(branches))
        if k == 0:
            continue
        lo, hi = manifold.alpha_range(b)
        cands += [(a, b) for a in latin_hypercube(k, manifold.dim, lo, hi, rng)]
    for k in range(0, len(cands), runner.batch_size):
        runner.run(cands[k : k + runner.batch_size])


METHOD = Method(
    "lhs",
    run,
    counts="evaluations",
    default=lambda manifold: DEFAULT_SAMPLES,
    solves=lambda count, branches, dim: count,
    rank=5,
)
