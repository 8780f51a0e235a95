r"""Balls (discs in 2-D): against the robot's capsules, or against one robot point or link segment.

- :class:`BallObstacle`: a ball that the robot's capsules (all, or ``links``) stay out of;
- :class:`SphereObstacle` (and its planar alias :class:`CircleObstacle`): a ball that a named
  robot point stays out of, the paper's obstacle (eq. 38): its residual is r = R² − d²;
- :class:`SegmentObstacle`: a ball that a link segment (between two robot points) stays out of.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ... import _checks
from ...exceptions import InvalidProblemError
from .geometry import sphere_capsule_distance
from .obstacle import Obstacle, Solid

__all__ = ["BallObstacle", "CircleObstacle", "SegmentObstacle", "SphereObstacle"]


@dataclass(frozen=True, eq=False)
class BallObstacle(Solid):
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
        return sphere_capsule_distance(self.center, self.radius, a, b, radius)


@dataclass(frozen=True, eq=False)
class _Ball(Obstacle):
    """A disc (2-D) or ball (3-D): its center, radius and the checks on them."""

    center: Sequence[float]
    radius: float

    def _validate(self) -> None:
        object.__setattr__(self, "center", _checks.vector("obstacle center", self.center))
        object.__setattr__(
            self, "radius", _checks.scalar("obstacle radius", self.radius, minimum=0, strict=True)
        )

    def _offset(self, robot, theta):
        """The vector from the center to the robot's point (or its link's point nearest the center)."""
        raise NotImplementedError  # pragma: no cover - interface

    paper_measure = True

    def residual(self, robot, theta, capsules=()):
        """The paper's distance measure (eq. 38): R² − d² [length units²], negative when clear."""
        d = self._offset(robot, theta)
        return self.radius**2 - ca.dot(d, d)

    def penetration(self, robot, theta, capsules=()):
        """R − d [length units], negative when clear."""
        d = self._offset(robot, theta)
        return self.radius - ca.sqrt(ca.dot(d, d))

    def check(self, robot) -> None:
        """Raise if the robot lacks a point, or the dimensions differ."""
        super().check(robot)
        if len(self.center) != robot.dim:
            raise InvalidProblemError(
                f"{self.name}: center has {len(self.center)} coordinates, robot points have {robot.dim}"
            )


@dataclass(frozen=True, eq=False)
class SphereObstacle(_Ball):
    r"""A disc (2-D) or ball (3-D) that a named robot point must stay out of.

    With d = ‖p(θ) − c‖ the distance of the point from the center: the residual is the paper's
    :math:`r(\theta) = R^2 - d^2` (eq. 38), the penetration R − d.

    Args:
        center: Center c, shape (dim,) [length units].
        radius: Radius R > 0 [length units].
        point: The robot point kept out, a name from ``robot.point_names``.
        name: A label for reports (default ``"obstacle@<point>"``).
    """

    center: Sequence[float]
    radius: float
    point: str = "ee"
    name: str = ""

    def __post_init__(self):
        self._validate()
        if not isinstance(self.point, str):
            raise InvalidProblemError(f"obstacle point must be a point name, got {self.point!r}")
        object.__setattr__(self, "name", self.name or f"obstacle@{self.point}")

    @property
    def robot_points(self) -> tuple[str, ...]:
        """``(point,)``."""
        return (self.point,)

    def _offset(self, robot, theta):
        return robot.point(self.point, theta) - self.center

    def __repr__(self) -> str:
        c = np.round(self.center, 6).tolist()
        return f"SphereObstacle(center={c}, radius={self.radius}, point={self.point!r})"


@dataclass(frozen=True, eq=False)
class SegmentObstacle(_Ball):
    r"""A disc or ball that a whole link segment (between two robot points) must stay out of.

    With the segment p_a(θ)–p_b(θ) and its point closest to the center c,
    :math:`s^* = \mathrm{clip}((c - p_a)\cdot(p_b - p_a)/\lVert p_b - p_a\rVert^2, 0, 1)` and
    d = ‖p_a + s*(p_b − p_a) − c‖: the residual is R² − d², the penetration R − d.

    The squared distance to a segment is continuously differentiable in θ (the minimum over s
    of a convex function with a unique minimizer), as smooth as the penalty max(0, r)² needs.

    Args:
        center: Center c, shape (dim,) [length units].
        radius: Radius R > 0 [length units].
        points: The two robot points that bound the segment, e.g. ``("joint2", "joint3")``.
        name: A label for reports (default ``"obstacle@<a>-<b>"``).
    """

    center: Sequence[float]
    radius: float
    points: tuple[str, str] = ("joint1", "ee")
    name: str = ""

    def __post_init__(self):
        self._validate()
        if len(self.points) != 2 or not all(isinstance(p, str) for p in self.points):
            raise InvalidProblemError(f"segment points must be two point names, got {self.points!r}")
        object.__setattr__(self, "points", tuple(self.points))
        object.__setattr__(self, "name", self.name or f"obstacle@{self.points[0]}-{self.points[1]}")

    @property
    def robot_points(self) -> tuple[str, ...]:
        """The segment's two ends."""
        return tuple(self.points)

    def _offset(self, robot, theta):
        a, b = (robot.point(p, theta) for p in self.points)
        ab = b - a
        s = ca.fmin(ca.fmax(ca.dot(self.center - a, ab) / ca.fmax(ca.dot(ab, ab), 1e-12), 0), 1)
        return a + s * ab - self.center


CircleObstacle = SphereObstacle
"""Alias of :class:`SphereObstacle` for planar problems."""
