"""Self-collision: the pairs of the robot's own capsules kept apart.

Every two capsules are a pair (:func:`self_collision_pairs`) except those that share a robot
point or are consecutive in the chain (adjacent links) and those that overlap at nearly every
pose within the joint limits (:data:`ALWAYS_TOUCHING` of :data:`SELF_SAMPLES` random poses: a
wrist's capsules around one joint, say); give ``SelfCollision(pairs=...)`` to choose yourself.

The automatic pairs are estimated before they are screened (:func:`check_pair_count`: the
candidate pairs, the distances screened, the rows of a direct solve on its grid): a Problem
warns above :data:`WARN_SELF_PAIRS` candidate pairs and is refused above :data:`MAX_SELF_PAIRS`,
with the estimate and how to cut it (fewer capsules, explicit pairs).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from itertools import combinations

import casadi as ca
import numpy as np

from ..._format import duration
from ...exceptions import InvalidProblemError
from .capsule import Capsule
from .drawing import Drawing
from .geometry import capsule_capsule_distance
from .obstacle import Obstacle

__all__ = [
    "ALWAYS_TOUCHING",
    "MAX_SELF_PAIRS",
    "SELF_SAMPLES",
    "WARN_SELF_PAIRS",
    "SelfCollision",
    "candidate_pairs",
    "check_pair_count",
    "self_collision_estimate",
    "self_collision_pairs",
]

#: A pair of capsules in contact at this share of :data:`SELF_SAMPLES` random poses (within the
#: joint limits) or more is "always touching" and left out of the self-collision pairs.
ALWAYS_TOUCHING = 0.95
#: Random poses sampled to find the always-touching capsule pairs.
SELF_SAMPLES = 200
#: Most candidate pairs (:func:`candidate_pairs`) the automatic self-collision accepts: above it a
#: Problem is refused before any work, with the estimate (:func:`self_collision_estimate`).
MAX_SELF_PAIRS = 2000
#: Candidate pairs above which the automatic self-collision warns with the estimate.
WARN_SELF_PAIRS = 300
# Measured on the shared 2-core machine (Panda capsules, 11 to 300): the exact distance at one
# pose 12 µs (the screening's worst case: every pair close), the model's build 0.07 s per pair.
_SCREEN_SECONDS = 12e-6
_MODEL_SECONDS_PER_PAIR = 0.07
_CHUNK = 2048  # candidate pairs screened at once (their balls at every pose: ~10 MB)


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
        if self.pairs is None:
            key = (id(robot), tuple(capsules))
            memo = self.__dict__.setdefault("_memo", {})  # a Problem asks several times
            if key not in memo:
                memo[key] = (robot, self_collision_pairs(robot, tuple(capsules)))
            return list(memo[key][1])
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
        ends = _ends(robot, theta, {c for pair in pairs for c in pair})
        if not isinstance(theta, ca.SX | ca.MX):
            return ca.vertcat(*[-capsule_capsule_distance(ends[a.name][0], ends[a.name][1], a.radius,
                                                          ends[b.name][0], ends[b.name][1], b.radius)
                                for a, b in pairs])  # fmt: skip
        d = _distance(robot.dim)  # written out on SX by CasADi, not op by op in Python
        return ca.vertcat(*[-d(*ends[a.name], a.radius, *ends[b.name], b.radius) for a, b in pairs])


@cache
def _distance(dim: int) -> ca.Function:
    """:func:`~redres.model.world.geometry.capsule_capsule_distance` as an SX Function in ``dim``
    dimensions: called on SX it writes the same expression out in CasADi (about 50× faster than
    the Python operations), mapped on numbers it is one call for many pairs."""
    a0, a1, b0, b1 = (ca.SX.sym(nm, dim) for nm in ("a0", "a1", "b0", "b1"))
    ra, rb = ca.SX.sym("ra"), ca.SX.sym("rb")
    return ca.Function("capsule_capsule", [a0, a1, ra, b0, b1, rb],
                       [capsule_capsule_distance(a0, a1, ra, b0, b1, rb)])  # fmt: skip


def _ends(robot, theta, capsules) -> dict:
    """Each capsule's two ends at θ, by name, the robot's points computed once (not per pair)."""
    points = robot.points(theta, volumes=True)
    return {
        c.name: tuple(points[p] if p in points else robot.point(p, theta) for p in c.points) for c in capsules
    }


def candidate_pairs(robot, capsules: Sequence[Capsule]) -> list[tuple[int, int]]:
    """The capsule pairs (indices) that are not adjacent — no robot point in common and not
    consecutive in the chain — and not disabled by the robot's SRDF (by the capsules' link names,
    :attr:`SerialChain.disabled_collisions <redres.SerialChain.disabled_collisions>`): the pairs
    :func:`self_collision_pairs` screens."""
    order = {p: i for i, p in enumerate(robot.point_names)}
    place = [min(order.get(p, 0) for p in c.points) for c in capsules]
    rank = np.argsort(np.argsort(place, kind="stable"), kind="stable")
    disabled: frozenset[frozenset[str]] = getattr(robot, "disabled_collisions", frozenset())
    return [
        (i, j)
        for i, j in combinations(range(len(capsules)), 2)
        if not set(capsules[i].points) & set(capsules[j].points)
        and abs(int(rank[i]) - int(rank[j])) > 1
        and frozenset((capsules[i].name, capsules[j].name)) not in disabled
    ]


def self_collision_estimate(pairs: int, N: int) -> dict[str, float]:
    """What ``pairs`` candidate pairs cost: ``{"pairs", "evaluations"`` (distances the screening
    computes at most, pairs × :data:`SELF_SAMPLES`), ``"screen_time"`` [s] (at most),
    ``"rows"`` (distance rows of a direct solve at most, pairs × (N + 1)), ``"model_time"`` [s]
    (the model's build, about)``}``."""
    return {
        "pairs": pairs,
        "evaluations": pairs * SELF_SAMPLES,
        "screen_time": pairs * SELF_SAMPLES * _SCREEN_SECONDS,
        "rows": pairs * (N + 1),
        "model_time": pairs * _MODEL_SECONDS_PER_PAIR,
    }


def check_pair_count(capsules: Sequence[Capsule], pairs: int, N: int) -> None:
    """Refuse above :data:`MAX_SELF_PAIRS` candidate pairs, warn above :data:`WARN_SELF_PAIRS`,
    each with the estimate and how to cut it (before any pair is screened).

    Raises:
        InvalidProblemError: More than :data:`MAX_SELF_PAIRS` candidate pairs.
    """
    if pairs <= WARN_SELF_PAIRS:
        return
    est = self_collision_estimate(pairs, N)
    what = (
        f"self_collision: {len(capsules)} capsules make {pairs:,} candidate pairs (all but adjacent "
        f"ones); screening them is up to {est['evaluations']:,} distances at {SELF_SAMPLES} poses "
        f"(~{duration(est['screen_time'])}), and each pair kept is a distance at every one of the "
        f"N + 1 = {N + 1} nodes (up to {est['rows']:,} rows; the model's build ~"
        f"{duration(est['model_time'])}, the solve's iterations grow with it)"
    )
    fix = (
        "give fewer capsules (capsules=[...], e.g. one per link), the pairs to keep apart "
        "(self_collision=[('a', 'b'), ...]), or self_collision=False"
    )
    if pairs > MAX_SELF_PAIRS:
        raise InvalidProblemError(f"{what}: more than MAX_SELF_PAIRS = {MAX_SELF_PAIRS:,}; {fix}")
    warnings.warn(f"{what}; to cut it, {fix}", UserWarning, stacklevel=5)


def self_collision_pairs(robot, capsules: tuple[Capsule, ...], rng=0) -> list[tuple[Capsule, Capsule]]:
    """The pairs of capsules to keep apart: all but the adjacent ones (sharing a robot point, or
    consecutive in the chain), those the robot's SRDF disables (:func:`candidate_pairs`) and those
    touching at :data:`ALWAYS_TOUCHING` of :data:`SELF_SAMPLES` random poses within the joint
    limits (±π without limits).

    The distances at the poses are numbers: the capsules' ends at every pose from one mapped
    Function of the robot's points; a pair whose bounding balls are apart at more than
    1 − :data:`ALWAYS_TOUCHING` of the poses is kept at once, and only the others get their
    exact distances, from one mapped distance Function (0.1 s for 30 capsules, where writing
    each pair's distance out symbolically took over a minute).
    """
    candidates = candidate_pairs(robot, capsules)
    if not candidates:
        return []
    lo, hi = (np.full(robot.n, -np.pi), np.full(robot.n, np.pi))
    if robot.joint_limits is not None:
        lo = np.where(np.isfinite(robot.joint_limits[0]), robot.joint_limits[0], -np.pi)
        hi = np.where(np.isfinite(robot.joint_limits[1]), robot.joint_limits[1], np.pi)
    poses = np.random.default_rng(rng).uniform(lo, hi, (SELF_SAMPLES, robot.n))
    th = ca.SX.sym("theta", robot.n)
    ends = _ends(robot, th, capsules)
    used = sorted({k for pair in candidates for k in pair})
    columns = ca.horzcat(*[ca.vertcat(*ends[capsules[k].name]) for k in used])  # (2 dim, capsules)
    at = np.array(ca.Function("ends", [th], [columns]).map(SELF_SAMPLES)(poses.T))  # (2 dim, caps poses)
    dim = at.shape[0] // 2
    at = at.reshape(2, dim, SELF_SAMPLES, len(used))  # (end, coordinate, pose, capsule)
    col = {k: c for c, k in enumerate(used)}
    first = np.array([col[i] for i, _ in candidates])
    second = np.array([col[j] for _, j in candidates])
    radii = np.array([capsules[k].radius for k in used])
    # a lower bound of each distance (the capsules' bounding balls): a pair whose balls are apart at
    # more than 1 − ALWAYS_TOUCHING of the poses is kept without its exact distance
    mid, half = 0.5 * (at[0] + at[1]), 0.5 * np.linalg.norm(at[1] - at[0], axis=0) + radii
    possible = np.empty(len(candidates))
    for s in range(0, len(candidates), _CHUNK):
        i, j = first[s : s + _CHUNK], second[s : s + _CHUNK]
        gap = np.linalg.norm(mid[:, :, i] - mid[:, :, j], axis=0) - half[:, i] - half[:, j]
        possible[s : s + _CHUNK] = np.mean(gap <= 1e-9 * (1 + np.abs(gap)), axis=0)
    touching = np.zeros(len(candidates))
    close = np.flatnonzero(possible >= ALWAYS_TOUCHING)
    if close.size:  # the exact distances of the pairs that may always touch, in one mapped call
        i, j = first[close], second[close]

        def side(cols, end):  # (dim, poses × pairs): an end of each pair's capsule at every pose
            return at[end][:, :, cols].reshape(dim, -1)

        r_a = np.repeat(radii[i][None, :], SELF_SAMPLES, axis=0).reshape(1, -1)
        r_b = np.repeat(radii[j][None, :], SELF_SAMPLES, axis=0).reshape(1, -1)
        args = [side(i, 0), side(i, 1), r_a, side(j, 0), side(j, 1), r_b]
        dist = np.array(_distance(dim).map(SELF_SAMPLES * close.size)(*args)).reshape(SELF_SAMPLES, -1)
        touching[close] = np.mean(dist <= 0, axis=0)
    return [(capsules[i], capsules[j]) for (i, j), share in zip(candidates, touching, strict=True)
            if share < ALWAYS_TOUCHING]  # fmt: skip
