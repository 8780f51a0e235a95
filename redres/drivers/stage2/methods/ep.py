"""Stage 2 by Fogel's evolutionary programming over (α, branch), as the paper suggests."""

from __future__ import annotations

import numpy as np

from ....exceptions import PoseError
from . import Method

__all__ = ["DEFAULT_EVALUATIONS"]

#: Default number of stage-1 solves.
DEFAULT_EVALUATIONS = 48


def run(runner, manifold, count: int, rng: np.random.Generator, plan) -> None:
    """Fogel's evolutionary programming over (α, branch) with ``count`` stage-1 solves.

    μ parents each make one child: σ' = σ·exp(τ·N(0,1)), α' = α + σ'·N(0, I); the branch flips
    with probability 0.15. Survivors by stochastic tournament: every one of the 2μ individuals
    meets q = 5 random opponents and scores a win for each it is no worse than; the μ highest
    scores survive. Unreachable (and, with ``skip_infeasible``, infeasible) α are re-drawn and do
    not count against the budget.
    """
    d, branches = manifold.dim, manifold.branches
    mu = max(2, min(8, count // 4))
    tau = 1.0 / np.sqrt(2.0 * np.sqrt(d))

    def draw_reachable(propose):
        for _ in range(200):
            a, b = propose()
            try:
                th = manifold.theta(a, b)
            except PoseError:
                continue
            if not runner.skip_infeasible or manifold.feasible(th):
                return a, b
        return propose()

    def uniform():
        b = branches[rng.integers(len(branches))]
        lo, hi = manifold.alpha_range(b)
        return rng.uniform(lo, hi, d), b

    parents = []
    for _ in range(mu):
        a, b = draw_reachable(uniform)
        lo, hi = manifold.alpha_range(b)
        parents.append([a, b, np.full(d, (hi - lo) / 6.0)])
    costs = [e.cost for e in runner.run([(p[0], p[1]) for p in parents])]
    used = mu
    while used + mu <= count:
        children = []
        for a, b, s in parents:
            drawn: list[np.ndarray] = []  # the step sizes of the draws, the last one kept

            def mutate(a=a, b=b, s=s, drawn=drawn):
                s2 = s * np.exp(tau * rng.standard_normal(d))
                b2 = branches[rng.integers(len(branches))] if rng.random() < 0.15 else b
                lo, hi = manifold.alpha_range(b2)
                a2 = a + s2 * rng.standard_normal(d)
                if d == 1:
                    a2 = lo + (a2 - lo) % (hi - lo)
                drawn.append(s2)
                return a2, b2

            a2, b2 = draw_reachable(mutate)
            children.append([a2, b2, drawn[-1]])
        ccosts = [e.cost for e in runner.run([(c[0], c[1]) for c in children])]
        used += mu
        pool, pcost = parents + children, np.array(costs + ccosts)
        wins = np.array(
            [np.sum(pcost[i] <= pcost[rng.integers(len(pool), size=5)]) for i in range(len(pool))]
        )
        order = np.lexsort((pcost, -wins))[:mu]
        parents = [pool[i] for i in order]
        costs = [float(pcost[i]) for i in order]


METHOD = Method(
    "ep",
    run,
    counts="evaluations",
    default=lambda manifold: DEFAULT_EVALUATIONS,
    solves=lambda count, branches, dim: count,
    rank=1,
)
