"""Stage 2 by CMA-ES (the optional ``cma`` package) over α on the manifold's chart (n − m >= 2)."""

from __future__ import annotations

import numpy as np

from ....exceptions import InvalidOptionError
from . import Method
from .ep import DEFAULT_EVALUATIONS

__all__: list[str] = []

#: The fitness of a pose with no finite Q*: above any cost, graded by how far the start is from
#: the limits so that a generation that draws only infeasible starts still points CMA-ES back.
NO_COST = 1e30


def fitness(manifold, evaluation) -> float:
    """The CMA-ES fitness of an evaluation: Q*, or :data:`NO_COST` × (1 + the start's
    infeasibility) (twice that for a pose that does not exist)."""
    if np.isfinite(evaluation.cost):
        return float(evaluation.cost)
    if not evaluation.theta0:
        return 2 * NO_COST
    return NO_COST * (1.0 + manifold.infeasibility(np.asarray(evaluation.theta0)))


def run(runner, manifold, count: int, rng: np.random.Generator, plan) -> None:
    """CMA-ES with ``count`` stage-1 solves on branch 0 of the chart, seeded from ``rng``."""
    import cma  # optional dependency, checked before the search starts

    lo, hi = manifold.alpha_range(manifold.branches[0])
    es = cma.CMAEvolutionStrategy(
        np.zeros(manifold.dim),
        (hi - lo) / 8.0,
        {"seed": runner.seed + 1, "maxfevals": count, "verbose": -9, "bounds": [lo, hi]},
    )
    used = 0
    while not es.stop() and used < count:
        xs = es.ask()[: count - used]
        evs = runner.run([(np.asarray(x), manifold.branches[0]) for x in xs])
        used += len(xs)
        if len(xs) < es.popsize:
            break
        es.tell(xs, [fitness(manifold, e) for e in evs])


def check(manifold, spec) -> None:
    """CMA-ES is not defined in one dimension."""
    if manifold.dim < 2:
        raise InvalidOptionError(
            "method='cma' needs n - m >= 2 (CMA-ES is not defined in one dimension); use 'ep' or 'grid'"
        )


METHOD = Method(
    "cma",
    run,
    counts="evaluations",
    default=lambda manifold: DEFAULT_EVALUATIONS,
    solves=lambda count, branches, dim: count,
    check=check,
    needs="cma",
    rank=2,
)
