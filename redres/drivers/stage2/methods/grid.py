"""Stage 2 by the paper's conventional search: equally spaced α on every branch."""

from __future__ import annotations

from ..resolution import half_lattice
from . import Method

__all__ = ["DEFAULT_GRID", "DEFAULT_GRID_PER_DIMENSION"]

#: Default grid points per branch for n − m = 1.
DEFAULT_GRID = 72
#: Default grid points per dimension for n − m >= 2.
DEFAULT_GRID_PER_DIMENSION = 6


def run(runner, manifold, count: int, rng, plan) -> None:
    """Evaluate :meth:`SelfMotionManifold.grid(count) <redres.SelfMotionManifold.grid>` in batches
    of ``runner.batch_size`` (warm starts come from earlier batches)."""
    cands = manifold.grid(count)
    for k in range(0, len(cands), runner.batch_size):
        runner.run(cands[k : k + runner.batch_size])


METHOD = Method(
    "grid",
    run,
    counts="grid_points",
    default=lambda manifold: DEFAULT_GRID if manifold.dim == 1 else DEFAULT_GRID_PER_DIMENSION,
    solves=lambda count, branches, dim: branches * count**dim,
    resolution=half_lattice,
    rank=0,
)
