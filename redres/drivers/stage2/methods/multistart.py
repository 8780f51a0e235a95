"""Stage 2 from poses spread over all of Γ: a free-initial-pose solve from each, the best kept."""

from __future__ import annotations

import numpy as np

from ....exceptions import InvalidOptionError
from ....solvers.registry import solver_names
from ..checkpoint import Evaluation, evaluation_key
from . import Method

__all__ = ["DEFAULT_STARTS", "MULTISTART_MAX_ITER"]

#: Default number of start poses (free-initial-pose solves) of a multistart.
DEFAULT_STARTS = 24
#: Iteration limit of each free-initial-pose solve of a multistart (part of its fingerprint): the
#: starts that converge do so well within it; those that do not run into any limit.
MULTISTART_MAX_ITER = 100


def plan(manifold, count: int, rng: np.random.Generator, skip_infeasible: bool) -> np.ndarray:
    """The spread set of start poses (K, n) (:meth:`~redres.SelfMotionManifold.spread`): part of what
    an evaluation means (its α is an index into it), so part of the checkpoint's fingerprint."""
    return manifold.spread(count, rng=rng, feasible_only=skip_infeasible)


def run(runner, manifold, count: int, rng, starts: np.ndarray) -> None:
    """One free-initial-pose solve from each pose of the spread set ``starts`` (K, n), the best kept.

    Evaluation k has α = (k,) (the index of its start pose in ``starts``), branch 0, and θ(t₀) the
    *optimized* initial pose the solve ended at, so that its controls V integrate from it to its
    cost. Every solve starts from the pseudoinverse motion (v = 0): no warm starts, so all K run at
    once on the executor; each stops after :data:`MULTISTART_MAX_ITER` iterations.
    """
    out: dict[int, Evaluation] = {}
    options = runner.solve_options(MULTISTART_MAX_ITER, free_initial_pose=True)
    jobs = {}
    for k, th in enumerate(starts):
        done = runner.reused(evaluation_key([float(k)], 0))
        if done is not None:
            out[k] = done
        else:
            jobs[k] = (np.asarray(th, float), None, options)
    try:
        runner.execute(jobs, lambda k, res: runner.finish(k, (np.array([float(k)]), 0, starts[k]), res, out))
    finally:  # an interrupted multistart keeps what finished, in the order of the spread set
        runner.evaluations += [out[k] for k in sorted(out)]


def check(manifold, spec) -> None:
    """Every start is refined by the solver's own free-initial-pose solve."""
    if not spec.free_initial_pose:
        able = solver_names(free_initial_pose=True)
        raise InvalidOptionError(
            f"method='multistart' refines every start with a free-initial-pose solve, which the "
            f"{spec.name} solver does not do; use a solver that does: {', '.join(able) or 'none registered'}"
        )


def fingerprint(starts) -> tuple:
    """The spread set (an evaluation's α is an index into it) and the cap of each solve."""
    return ("multistart", MULTISTART_MAX_ITER, np.asarray(starts, float))


METHOD = Method(
    "multistart",
    run,
    counts="starts",
    default=lambda manifold: DEFAULT_STARTS,
    solves=lambda count, branches, dim: count,
    check=check,
    plan=plan,
    fingerprint=fingerprint,
    refinement=None,  # every solve optimizes its pose already
    rank=4,
)
