"""A broad phase for the obstacle pairs: which (obstacle, capsule) and (capsule, capsule) pairs a
motion comes near, and the problem that keeps only those.

A work cell's step grows with its pairs (about 9 000 instructions per capsule–box pair, 1 000
per capsule–capsule pair): the NLP of a 7-dof arm with nine capsules, a box and self-collision
is ten times the size of the one without volumes. Most pairs stay far apart along a motion
that follows the path; their penalty (``max(0, depth)²``) and their hard constraints are then
inactive, so the NLP without them has the same optimum. :func:`pair_clearances` measures every
pair along a motion (numbers, the exact distances), :func:`screened_problem` keeps the pairs
within a margin (each with its penalty weight). A solver screens on its initial motion, solves
the smaller NLP, measures every pair again on the answer and adds back any that came within half
the margin
(:mod:`redres.solvers.screening`); the Solution is made on the whole problem, so its cost and
verdict count every pair.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .obstacle import Solid
from .self_collision import SelfCollision

if TYPE_CHECKING:
    from ..problem import Problem

__all__ = [
    "SCREEN_MARGIN_SHARE",
    "pair_clearance_function",
    "pair_clearances",
    "pair_rows",
    "screened_problem",
]

#: The default margin of the broad phase as a share of the robot's reach (0.055 m on the Panda).
SCREEN_MARGIN_SHARE = 0.05


def pair_rows(problem: Problem) -> list[tuple[int, str]]:
    """``(obstacle index, pair name)`` of every pair of the problem's volumes, in the order of
    :attr:`Problem.obstacle_pairs <redres.Problem.obstacle_pairs>`."""
    return [(i, p) for i, pairs in enumerate(problem.obstacle_pairs) for p in pairs]


def pair_clearance_function(problem: Problem) -> ca.Function:
    """θ (n,) -> the signed distance of every pair [length units] (positive when clear), shape
    (pairs,), in the order of :func:`pair_rows`; built once per problem (a fraction of a second:
    the distances are calls of their cached Functions; :meth:`Problem.derived
    <redres.Problem.derived>`)."""

    def build() -> ca.Function:
        th = ca.SX.sym("theta", problem.n)
        parts = [-ob.penetration(problem.robot, th, problem.capsules) for ob in problem.obstacles]
        d = ca.vertcat(*parts) if parts else ca.SX(0, 1)
        return ca.Function("pair_clearance", [th], [d], {"cse": True})

    return problem.derived(("pair_clearance",), build)


def pair_clearances(problem: Problem, theta: np.ndarray, per_interval: int = 4) -> np.ndarray:
    """The least signed distance of every pair over a motion [length units], shape (pairs,).

    Args:
        problem: The problem whose pairs are measured (:func:`pair_rows`).
        theta: The motion at the nodes [rad], shape (K, n).
        per_interval: Poses measured per interval, linearly between the nodes (a broad phase
            with a margin: the verdict measures the answer exactly).
    """
    theta = np.asarray(theta, float)
    if not problem.obstacles:
        return np.zeros(0)
    s = np.linspace(0.0, 1.0, per_interval, endpoint=False)
    poses = (theta[:-1, None, :] * (1 - s)[:, None] + theta[1:, None, :] * s[:, None]).reshape(-1, problem.n)
    poses = np.vstack([poses, theta[-1:]])
    f = pair_clearance_function(problem)
    d = np.array(f.map(poses.shape[0])(poses.T)).reshape(f.size1_out(0), -1)
    return d.min(axis=1) if d.size else np.zeros(0)


def screened_problem(problem: Problem, keep: set[tuple[int, str]]) -> Problem:
    """The problem with only the pairs in ``keep`` (as :func:`pair_rows` names them); the problem
    itself when every pair is kept. Each kept row keeps its penalty weight; an obstacle with no
    pair kept is left out; the self-collision keeps its kept pairs by name."""
    rows = pair_rows(problem)
    if all(r in keep for r in rows):
        return problem
    obstacles: list = []
    own: list[tuple[str, str]] | bool = False
    for i, ob in enumerate(problem.obstacles):
        kept = [p for j, p in rows if j == i and (j, p) in keep]
        if isinstance(ob, SelfCollision):
            pairs = _self_pairs(ob, problem, kept)
            if pairs and getattr(ob, "automatic", False):
                own = pairs
            elif pairs:
                obstacles.append(dataclasses.replace(ob, pairs=pairs))
        elif isinstance(ob, Solid) and not ob.paper_measure:
            caps = [c for c in ob.applies_to(problem.capsules or ()) if f"capsule {c.name}" in kept]
            if caps:
                obstacles.append(dataclasses.replace(ob, links=tuple(c.name for c in caps)))  # type: ignore[type-var]
        elif kept:  # a point or segment ball: one pair, all or nothing
            obstacles.append(ob)
    phi = np.broadcast_to(
        np.asarray(problem.state_penalty_weights, float), (len(problem.state_constraint_names),)
    )
    joints = len(phi) - len(rows)  # the joint-limit rows come first, then one per pair
    kept_phi = [*phi[:joints], *(w for r, w in zip(rows, phi[joints:], strict=True) if r in keep)]
    return problem.replace(obstacles=tuple(obstacles), self_collision=own, state_penalty_weights=kept_phi)


def _self_pairs(ob: SelfCollision, problem: Problem, kept: list[str]) -> list[tuple[str, str]]:
    """The capsule-name pairs of ``ob`` whose row names are in ``kept``."""
    names = ob.pair_names(problem.robot, problem.capsules or ())
    every = ob.pairs_of(problem.robot, problem.capsules or ())
    return [(a.name, b.name) for name, (a, b) in zip(names, every, strict=True) if name in kept]
