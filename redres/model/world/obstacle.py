r"""Obstacles as state inequality constraints r(θ) <= 0 (eq. 8), each measuring itself.

Every obstacle gives two numbers of a pose θ, both CasADi expressions (and numbers on numbers):

- :meth:`Obstacle.penetration`: the penetration depth R − d [length units], d the distance of
  the robot's point or link from the obstacle's center: > 0 inside, <= 0 when clear. The verdict
  (:mod:`redres.results.verdict`), :meth:`Solution.violations <redres.Solution.violations>` and
  the plots report this, under the obstacle's name.
- :meth:`Obstacle.residual`: the residual r(θ) of the penalty (eq. 12), r <= 0 when clear. For
  the spheres of this module it is the paper's distance measure (eq. 38), r = R² − d², in
  squared length units; it is positive exactly where the penetration is.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import _checks
from ..exceptions import InvalidProblemError
from .kinematics import function_hash

__all__ = ["CircleObstacle", "Obstacle", "SegmentObstacle", "SphereObstacle"]


class Obstacle:
    """Base of the obstacles: a named state constraint that measures itself.

    A subclass defines :meth:`residual` (the penalty's r(θ), <= 0 when clear),
    :meth:`penetration` (the depth [length units], <= 0 when clear), :attr:`robot_points` (the
    robot points it concerns) and may refine :meth:`check`.

    Attributes:
        name: A label for reports.
    """

    name: str

    @property
    def robot_points(self) -> tuple[str, ...]:  # pragma: no cover - interface
        """The names of the robot points the obstacle keeps out (one point, or a link's two ends)."""
        raise NotImplementedError

    @property
    def location(self) -> str:
        """What of the robot it concerns, for reports: ``"point ee"`` or ``"segment joint2-joint3"``."""
        pts = self.robot_points
        return f"point {pts[0]}" if len(pts) == 1 else f"segment {'-'.join(pts)}"

    def pair_names(self, robot, capsules=()) -> tuple[str, ...]:
        """One name per row of :meth:`penetration` (a pair of the obstacle with a part of the robot);
        one row, :attr:`location`, for an obstacle against a point or a segment."""
        return (self.location,)

    def residual(self, robot, theta, capsules=()):  # pragma: no cover - interface
        """The penalty residual r(θ) (<= 0 when clear) as a CasADi expression of ``theta``, one row
        per pair (``capsules``: the problem's link capsules, for obstacles that use them)."""
        raise NotImplementedError

    def penetration(self, robot, theta, capsules=()):  # pragma: no cover - interface
        """The penetration depth [length units] (<= 0 when clear) as a CasADi expression of
        ``theta``, one row per pair."""
        raise NotImplementedError

    #: Whether :meth:`residual` is the paper's distance measure R² − d² (``obstacle_penalty="paper"``).
    paper_measure = False

    def constraint(self, robot, theta):
        """Deprecated name of :meth:`residual` (redres < 0.4)."""
        warnings.warn("Obstacle.constraint is now Obstacle.residual", DeprecationWarning, stacklevel=2)
        return self.residual(robot, theta)

    def check(self, robot) -> None:
        """Raise if the robot lacks one of :attr:`robot_points`."""
        th = ca.SX.sym("theta", robot.n)
        for p in self.robot_points:
            robot.point(p, th)  # raises UnknownPointError

    def fingerprint(self, robot, capsules=()) -> str:
        """A content hash of the residual r(θ) on ``robot`` (what the cost depends on) and of the name."""
        th = ca.SX.sym("theta", robot.n)
        return function_hash(ca.Function("r", [th], [self.residual(robot, th)]), self.name)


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
