"""Self-collision: the pairs of the robot's own capsules kept apart.

Every two capsules are a pair (:func:`self_collision_pairs`) except those that share a robot
point or are consecutive in the chain (adjacent links) and those that overlap at nearly every
pose within the joint limits (:data:`ALWAYS_TOUCHING` of :data:`SELF_SAMPLES` random poses: a
wrist's capsules around one joint, say); give ``SelfCollision(pairs=...)`` to choose yourself.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations

import casadi as ca
import numpy as np

from ...exceptions import InvalidProblemError
from .capsule import Capsule
from .drawing import Drawing
from .geometry import capsule_capsule_distance
from .obstacle import Obstacle

__all__ = ["ALWAYS_TOUCHING", "SELF_SAMPLES", "SelfCollision", "self_collision_pairs"]

#: A pair of capsules in contact at this share of :data:`SELF_SAMPLES` random poses (within the
#: joint limits) or more is "always touching" and left out of the self-collision pairs.
ALWAYS_TOUCHING = 0.95
#: Random poses sampled to find the always-touching capsule pairs.
SELF_SAMPLES = 200


@dataclass(frozen=True, eq=False)
class SelfCollision(Obstacle):
    """The robot's capsules kept apart: one pair per two capsules (see :func:`self_collision_pairs`).

    Args:
        pairs: The capsule pairs by name, ``[("upper_arm", "forearm"), ...]``; None: the rule of
            :func:`self_collision_pairs` (non-adjacent, not always touching); kept as a tuple.
        name: A label for reports (default ``"self_collision"``).
    """

    pairs: Sequence[tuple[str, str]] | None = None
    name: str = "self_collision"
    links: tuple[str, ...] | None = None
    automatic: bool = False  # added by the Problem (self_collision=...), not by the user

    def __post_init__(self):
        if self.pairs is not None:
            try:
                pairs = tuple((str(a), str(b)) for a, b in self.pairs)
            except (TypeError, ValueError) as e:
                raise InvalidProblemError(
                    f"self_collision pairs must be pairs of capsule names, got {self.pairs!r}"
                ) from e
            object.__setattr__(self, "pairs", pairs)

    def pair_names(self, robot, capsules: Sequence[Capsule] = ()) -> tuple[str, ...]:
        return tuple(f"capsules {a.name}-{b.name}" for a, b in self.pairs_of(robot, capsules))

    def pairs_of(self, robot, capsules: Sequence[Capsule]) -> list[tuple[Capsule, Capsule]]:
        """The capsule pairs kept apart on ``robot``: :attr:`pairs`, or the rule's
        (:func:`self_collision_pairs`, sampled once per robot and capsules)."""
        by_name = {c.name: c for c in capsules}
        if self.pairs is None:  # the rule samples 200 poses: once per robot and capsules
            key = (id(robot), tuple(id(c) for c in capsules))
            memo = self.__dict__.setdefault("_rule_pairs", {})
            if key not in memo:
                memo[key] = (robot, tuple(capsules), self_collision_pairs(robot, tuple(capsules)))
            return list(memo[key][2])
        missing = sorted({k for p in self.pairs for k in p} - set(by_name))
        if missing:
            raise InvalidProblemError(f"self_collision: no capsule(s) {missing}; capsules: {list(by_name)}")
        return [(by_name[a], by_name[b]) for a, b in self.pairs]

    def drawing(self, dim: int) -> Drawing:
        """Nothing of its own: the figures draw the capsules with the arm."""
        return Drawing()

    def penetration(self, robot, theta, capsules: Sequence[Capsule] = ()):
        """−d of every pair of capsules (> 0 where they overlap) [length units], shape (pairs,)."""
        pairs = self.pairs_of(robot, capsules)
        if not pairs:
            return ca.SX(0, 1)
        return ca.vertcat(
            *[-capsule_capsule_distance(*a.ends(robot, theta), a.radius, *b.ends(robot, theta), b.radius)
              for a, b in pairs]
        )  # fmt: skip


def self_collision_pairs(robot, capsules: tuple[Capsule, ...], rng=0) -> list[tuple[Capsule, Capsule]]:
    """The pairs of capsules to keep apart: all but the adjacent ones (sharing a robot point, or
    consecutive in the chain), those the robot's SRDF disables (by the capsules' link names,
    :attr:`SerialChain.disabled_collisions <redres.SerialChain.disabled_collisions>`) and those
    touching at :data:`ALWAYS_TOUCHING` of :data:`SELF_SAMPLES` random poses within the joint
    limits (±π without limits)."""
    order = {p: i for i, p in enumerate(robot.point_names)}
    place = [min(order.get(p, 0) for p in c.points) for c in capsules]
    rank = np.argsort(np.argsort(place, kind="stable"), kind="stable")
    disabled: frozenset[frozenset[str]] = getattr(robot, "disabled_collisions", frozenset())
    candidates = [
        (i, j)
        for i, j in combinations(range(len(capsules)), 2)
        if not set(capsules[i].points) & set(capsules[j].points)
        and abs(int(rank[i]) - int(rank[j])) > 1
        and frozenset((capsules[i].name, capsules[j].name)) not in disabled
    ]
    if not candidates:
        return []
    lo, hi = (np.full(robot.n, -np.pi), np.full(robot.n, np.pi))
    if robot.joint_limits is not None:
        lo = np.where(np.isfinite(robot.joint_limits[0]), robot.joint_limits[0], -np.pi)
        hi = np.where(np.isfinite(robot.joint_limits[1]), robot.joint_limits[1], np.pi)
    th = ca.SX.sym("theta", robot.n)
    d = ca.vertcat(
        *[capsule_capsule_distance(*capsules[i].ends(robot, th), capsules[i].radius,
                                   *capsules[j].ends(robot, th), capsules[j].radius)
          for i, j in candidates]
    )  # fmt: skip
    poses = np.random.default_rng(rng).uniform(lo, hi, (SELF_SAMPLES, robot.n))
    dist = np.array(ca.Function("d", [th], [d]).map(SELF_SAMPLES)(poses.T)).reshape(len(candidates), -1)
    touching = np.mean(dist <= 0, axis=1)
    return [(capsules[i], capsules[j]) for (i, j), share in zip(candidates, touching, strict=True)
            if share < ALWAYS_TOUCHING]  # fmt: skip
