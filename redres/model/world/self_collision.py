r"""A work cell with volumes: link capsules, world obstacles against them, self-collision.

A robot's links are **capsules** (:class:`Capsule`: the segment between two of the robot's named
points, with a radius), given by the user (``Problem(capsules=...)``) or read from a URDF's
``<collision>`` primitives (``SerialChain.from_urdf(..., collision=True)``, the robot's
``capsules``). World obstacles keep every capsule (or the ones named) out:

- :class:`BallObstacle` (a sphere), :class:`CapsuleObstacle` (a capsule fixed in the world),
  :class:`HalfSpaceObstacle` (the solid side ``{x : n·x <= offset}`` of a plane: a table, a
  wall), :class:`BoxObstacle` (an oriented solid box);
- :class:`SelfCollision`: pairs of capsules of the robot itself.

Each obstacle is one *pair* per capsule it applies to, and each pair one signed distance d in
length units (:mod:`redres.model.geometry`: exact, finite with finite derivatives everywhere;
corners and parallel segments are handled as documented there): the obstacle's
:meth:`~Obstacle.penetration` is −d per pair (> 0 inside), its penalty residual that depth over
the problem's ``obstacle_scale`` (``obstacle_penalty="depth"``), and the verdict reports the
deepest pair, naming it.

Self-collision pairs (:func:`self_collision_pairs`): every two capsules except those that share a
robot point or are consecutive in the chain (adjacent links) and those that overlap at nearly
every pose within the joint limits (:data:`ALWAYS_TOUCHING` of :data:`SELF_SAMPLES` random poses:
a wrist's capsules around one joint, say); give ``SelfCollision(pairs=...)`` to choose yourself.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import combinations
from typing import Any

import casadi as ca
import numpy as np

from .. import _checks
from ..exceptions import InvalidProblemError
from . import geometry as geo
from .kinematics import function_hash
from .obstacles import Obstacle

__all__ = [
    "ALWAYS_TOUCHING",
    "SELF_SAMPLES",
    "BallObstacle",
    "BoxObstacle",
    "Capsule",
    "CapsuleObstacle",
    "HalfSpaceObstacle",
    "SelfCollision",
    "capsules_of",
    "self_collision_pairs",
]

#: A pair of capsules in contact at this share of :data:`SELF_SAMPLES` random poses (within the
#: joint limits) or more is "always touching" and left out of the self-collision pairs.
ALWAYS_TOUCHING = 0.95
#: Random poses sampled to find the always-touching capsule pairs.
SELF_SAMPLES = 200


@dataclass(frozen=True)
class Capsule:
    """A robot link's volume: the segment between two named robot points, with a radius.

    Args:
        name: A label for reports (e.g. the URDF link's name).
        points: The two robot points, e.g. ``("joint2", "joint3")`` (the same point twice: a ball).
        radius: The radius >= 0 [length units].
    """

    name: str
    points: tuple[str, str]
    radius: float

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise InvalidProblemError(f"a capsule needs a name, got {self.name!r}")
        if len(self.points) != 2 or not all(isinstance(p, str) for p in self.points):
            raise InvalidProblemError(
                f"capsule {self.name}: points must be two point names, got {self.points!r}"
            )
        object.__setattr__(self, "points", tuple(self.points))
        object.__setattr__(
            self, "radius", _checks.scalar(f"capsule {self.name} radius", self.radius, minimum=0)
        )

    def ends(self, robot, theta) -> tuple[Any, Any]:
        """The core's two ends at θ (CasADi or numbers)."""
        a, b = self.points
        return robot.point(a, theta), robot.point(b, theta)


def capsules_of(value, robot) -> tuple[Capsule, ...]:
    """``Problem(capsules=...)`` as a tuple, checked against the robot (None: the robot's own)."""
    caps = tuple(getattr(robot, "capsules", ())) if value is None else tuple(value)
    th = ca.SX.sym("theta", robot.n)
    for c in caps:
        if not isinstance(c, Capsule):
            raise InvalidProblemError(f"capsules must be redres Capsules, got {type(c).__name__}")
        for p in c.points:
            robot.point(p, th)  # raises UnknownPointError
    names = [c.name for c in caps]
    if len(set(names)) != len(names):
        raise InvalidProblemError(f"capsule names must be distinct, got {names}")
    return caps


class _Volumes(Obstacle):
    """An obstacle against capsules: one pair per capsule (see the module docstring)."""

    links: tuple[str, ...] | None

    def applies_to(self, capsules: Sequence[Capsule]) -> tuple[Capsule, ...]:
        """The capsules this obstacle keeps out (``links``, or all)."""
        if self.links is None:
            return tuple(capsules)
        by_name = {c.name: c for c in capsules}
        missing = [k for k in self.links if k not in by_name]
        if missing:
            raise InvalidProblemError(
                f"{self.name}: no capsule(s) {missing}; the problem's capsules: {list(by_name) or 'none'}"
            )
        return tuple(by_name[k] for k in self.links)

    def pair_names(self, robot, capsules: Sequence[Capsule] = ()) -> tuple[str, ...]:
        """One name per pair: the capsule each row concerns."""
        return tuple(f"capsule {c.name}" for c in self.applies_to(capsules))

    def distance(self, a, b, radius):  # pragma: no cover - interface
        """The signed distance [length units] of a capsule (core a–b, radius) from the obstacle."""
        raise NotImplementedError

    def penetration(self, robot, theta, capsules: Sequence[Capsule] = ()):
        """−d of every pair (> 0 inside) [length units], shape (pairs,)."""
        caps = self.applies_to(capsules)
        if not caps:
            raise InvalidProblemError(
                f"{self.name} keeps the robot's capsules out, but the problem has none: give "
                "Problem(capsules=[rr.Capsule(...)]) or read them from the URDF (collision=True)"
            )
        return ca.vertcat(*[-self.distance(*c.ends(robot, theta), c.radius) for c in caps])

    def residual(self, robot, theta, capsules: Sequence[Capsule] = ()):
        raise InvalidProblemError(
            f"{self.name}: the paper's distance measure R² − d² is defined for spheres against robot "
            "points only; use obstacle_penalty='depth'"
        )

    @property
    def robot_points(self) -> tuple[str, ...]:
        return ()

    def check(self, robot) -> None:
        """Nothing to check on the robot alone (the capsules are checked with the problem)."""

    def fingerprint(self, robot, capsules: Sequence[Capsule] = ()) -> str:
        """A content hash of the pairs' depths on ``robot`` and of the obstacle's name."""
        th = ca.SX.sym("theta", robot.n)
        return function_hash(ca.Function("d", [th], [self.penetration(robot, th, capsules)]), self.name)

    def _set_links(self, links) -> None:
        if links is not None:
            if isinstance(links, str) or not all(isinstance(k, str) for k in links):
                raise InvalidProblemError(f"{self.name}: links must be capsule names, got {links!r}")
            links = tuple(links)
        object.__setattr__(self, "links", links)


@dataclass(frozen=True, eq=False)
class BallObstacle(_Volumes):
    """A ball that the robot's capsules (all, or ``links``) must stay out of.

    Args:
        center: Center, shape (dim,) [length units].
        radius: Radius > 0 [length units].
        links: Names of the capsules it applies to; None: all of them.
        name: A label for reports (default ``"ball"``).
    """

    center: Sequence[float]
    radius: float
    links: tuple[str, ...] | None = None
    name: str = "ball"

    def __post_init__(self):
        object.__setattr__(self, "center", _checks.vector("ball center", self.center))
        object.__setattr__(self, "radius", _checks.positive("ball radius", self.radius))
        self._set_links(self.links)

    def distance(self, a, b, radius):
        return geo.sphere_capsule_distance(self.center, self.radius, a, b, radius)


@dataclass(frozen=True, eq=False)
class CapsuleObstacle(_Volumes):
    """A capsule fixed in the world (a bar, a pipe) that the robot's capsules must stay out of.

    Args:
        a, b: The core's ends, shape (dim,) each [length units].
        radius: Radius >= 0 [length units].
        links: Names of the capsules it applies to; None: all of them.
        name: A label for reports (default ``"capsule"``).
    """

    a: Sequence[float]
    b: Sequence[float]
    radius: float
    links: tuple[str, ...] | None = None
    name: str = "capsule"

    def __post_init__(self):
        object.__setattr__(self, "a", _checks.vector("capsule obstacle end a", self.a))
        object.__setattr__(self, "b", _checks.vector("capsule obstacle end b", self.b, len(self.a)))
        object.__setattr__(self, "radius", _checks.scalar("capsule obstacle radius", self.radius, minimum=0))
        self._set_links(self.links)

    def distance(self, a, b, radius):
        return geo.capsule_capsule_distance(self.a, self.b, self.radius, a, b, radius)


@dataclass(frozen=True, eq=False)
class HalfSpaceObstacle(_Volumes):
    """The solid side ``{x : normal·x <= offset}`` of a plane: a table top, a wall, a floor.

    ``HalfSpaceObstacle((0, 0, 1), 0.75)`` is a table whose top is at z = 0.75 m: every capsule
    must stay above it.

    Args:
        normal: The plane's normal, pointing out of the solid, shape (dim,), nonzero.
        offset: The plane is ``normal·x = offset`` (with a unit normal: its height along it)
            [length units].
        links: Names of the capsules it applies to; None: all of them.
        name: A label for reports (default ``"half-space"``).
    """

    normal: Sequence[float]
    offset: float
    links: tuple[str, ...] | None = None
    name: str = "half-space"

    def __post_init__(self):
        normal = _checks.vector("half-space normal", self.normal)
        length = float(np.linalg.norm(normal))
        if length == 0:
            raise InvalidProblemError("half-space normal must be nonzero")
        object.__setattr__(self, "normal", _checks.frozen(normal / length))
        object.__setattr__(self, "offset", _checks.scalar("half-space offset", self.offset) / length)
        self._set_links(self.links)

    def distance(self, a, b, radius):
        return geo.capsule_halfspace_distance(a, b, radius, self.normal, self.offset)


@dataclass(frozen=True, eq=False)
class BoxObstacle(_Volumes):
    """A solid oriented box that the robot's capsules must stay out of.

    Args:
        center: Center, shape (dim,) [length units].
        half_extents: Half its size along its own axes, shape (dim,), >= 0 [length units].
        rotation: Its axes in the base frame (columns), shape (dim, dim), orthonormal; None:
            aligned with the base frame.
        links: Names of the capsules it applies to; None: all of them.
        name: A label for reports (default ``"box"``).
    """

    center: Sequence[float]
    half_extents: Sequence[float]
    rotation: Sequence[Sequence[float]] | None = None
    links: tuple[str, ...] | None = None
    name: str = "box"

    def __post_init__(self):
        c = _checks.vector("box center", self.center)
        h = _checks.vector("box half_extents", self.half_extents, c.size)
        if np.any(h < 0):
            raise InvalidProblemError(f"box half_extents must be >= 0, got {h.tolist()}")
        R = np.eye(c.size) if self.rotation is None else np.asarray(self.rotation, float)
        if R.shape != (c.size, c.size) or not np.allclose(R.T @ R, np.eye(c.size), atol=1e-9):
            raise InvalidProblemError(f"box rotation must be an orthonormal {c.size}x{c.size} matrix")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "half_extents", h)
        object.__setattr__(self, "rotation", _checks.frozen(R.copy()))
        self._set_links(self.links)

    def distance(self, a, b, radius):
        return geo.capsule_box_distance(a, b, radius, self.center, self.rotation, self.half_extents)


@dataclass(frozen=True, eq=False)
class SelfCollision(_Volumes):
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
        return tuple(f"capsules {a.name}-{b.name}" for a, b in self._pairs(robot, capsules))

    def _pairs(self, robot, capsules) -> list[tuple[Capsule, Capsule]]:
        by_name = {c.name: c for c in capsules}
        if self.pairs is None:
            return self_collision_pairs(robot, tuple(capsules))
        missing = sorted({k for p in self.pairs for k in p} - set(by_name))
        if missing:
            raise InvalidProblemError(f"self_collision: no capsule(s) {missing}; capsules: {list(by_name)}")
        return [(by_name[a], by_name[b]) for a, b in self.pairs]

    def penetration(self, robot, theta, capsules: Sequence[Capsule] = ()):
        pairs = self._pairs(robot, capsules)
        if not pairs:
            return ca.SX(0, 1)
        return ca.vertcat(
            *[-geo.capsule_capsule_distance(*a.ends(robot, theta), a.radius, *b.ends(robot, theta), b.radius)
              for a, b in pairs]
        )  # fmt: skip


def self_collision_pairs(robot, capsules: tuple[Capsule, ...], rng=0) -> list[tuple[Capsule, Capsule]]:
    """The pairs of capsules to keep apart: all but the adjacent ones (sharing a robot point, or
    consecutive in the chain) and those touching at :data:`ALWAYS_TOUCHING` of
    :data:`SELF_SAMPLES` random poses within the joint limits (±π without limits)."""
    order = {p: i for i, p in enumerate(robot.point_names)}
    place = [min(order.get(p, 0) for p in c.points) for c in capsules]
    rank = np.argsort(np.argsort(place, kind="stable"), kind="stable")
    candidates = [
        (i, j)
        for i, j in combinations(range(len(capsules)), 2)
        if not set(capsules[i].points) & set(capsules[j].points) and abs(int(rank[i]) - int(rank[j])) > 1
    ]
    if not candidates:
        return []
    lo, hi = (np.full(robot.n, -np.pi), np.full(robot.n, np.pi))
    if robot.joint_limits is not None:
        lo = np.where(np.isfinite(robot.joint_limits[0]), robot.joint_limits[0], -np.pi)
        hi = np.where(np.isfinite(robot.joint_limits[1]), robot.joint_limits[1], np.pi)
    th = ca.SX.sym("theta", robot.n)
    d = ca.vertcat(
        *[geo.capsule_capsule_distance(*capsules[i].ends(robot, th), capsules[i].radius,
                                       *capsules[j].ends(robot, th), capsules[j].radius)
          for i, j in candidates]
    )  # fmt: skip
    poses = np.random.default_rng(rng).uniform(lo, hi, (SELF_SAMPLES, robot.n))
    dist = np.array(ca.Function("d", [th], [d]).map(SELF_SAMPLES)(poses.T)).reshape(len(candidates), -1)
    touching = np.mean(dist <= 0, axis=1)
    return [(capsules[i], capsules[j]) for (i, j), share in zip(candidates, touching, strict=True)
            if share < ALWAYS_TOUCHING]  # fmt: skip
