"""Obstacles and their distance measures, as state inequality constraints r(θ) <= 0 (eq. 8)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import _checks
from .exceptions import InvalidProblemError
from .kinematics import function_hash

__all__ = ["CircleObstacle", "Obstacle", "SegmentObstacle", "SphereObstacle"]


class Obstacle:
    """Base of the obstacles: a state constraint r(θ) <= 0 with a name.

    Subclasses define :meth:`constraint` (a CasADi expression of θ) and :meth:`check`.
    """

    name: str

    def constraint(self, robot, theta: ca.SX) -> ca.SX:  # pragma: no cover - interface
        raise NotImplementedError

    def check(self, robot) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    def fingerprint(self, robot) -> str:
        """A content hash of the constraint r(θ) on ``robot`` and of the obstacle's name."""
        th = ca.SX.sym("theta", robot.n)
        return function_hash(ca.Function("r", [th], [self.constraint(robot, th)]), self.name)


@dataclass(frozen=True, eq=False)
class SphereObstacle(Obstacle):
    r"""A disc (2-D) or ball (3-D) that a named robot point must stay out of.

    The constraint is the paper's distance measure (eq. 38):

    .. math:: r(\theta) = R^2 - \lVert p(\theta) - c \rVert^2 \le 0.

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
        object.__setattr__(self, "center", _checks.vector("obstacle center", self.center))
        object.__setattr__(
            self, "radius", _checks.scalar("obstacle radius", self.radius, minimum=0, strict=True)
        )
        if not isinstance(self.point, str):
            raise InvalidProblemError(f"obstacle point must be a point name, got {self.point!r}")
        object.__setattr__(self, "name", self.name or f"obstacle@{self.point}")

    def constraint(self, robot, theta: ca.SX) -> ca.SX:
        """The constraint value r(θ) (negative when clear) as a CasADi expression."""
        d = robot.point(self.point, theta) - self.center
        return self.radius**2 - ca.dot(d, d)

    def check(self, robot) -> None:
        """Raise if the robot lacks the point, or the dimensions differ."""
        robot.point(self.point, ca.SX.sym("theta", robot.n))  # raises UnknownPointError
        if self.center.size != robot.dim:
            raise InvalidProblemError(
                f"{self.name}: center has {self.center.size} coordinates, robot points have {robot.dim}"
            )

    def __repr__(self) -> str:
        c = np.round(self.center, 6).tolist()
        return f"SphereObstacle(center={c}, radius={self.radius}, point={self.point!r})"


@dataclass(frozen=True, eq=False)
class SegmentObstacle(Obstacle):
    r"""A disc or ball that a whole link segment (between two robot points) must stay out of.

    With the segment p_a(θ)–p_b(θ) and its point closest to the center c,
    :math:`s^* = \mathrm{clip}((c - p_a)\cdot(p_b - p_a)/\lVert p_b - p_a\rVert^2, 0, 1)`,

    .. math:: r(\theta) = R^2 - \lVert p_a + s^*(p_b - p_a) - c \rVert^2 \le 0.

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
        object.__setattr__(self, "center", _checks.vector("obstacle center", self.center))
        object.__setattr__(
            self, "radius", _checks.scalar("obstacle radius", self.radius, minimum=0, strict=True)
        )
        if len(self.points) != 2 or not all(isinstance(p, str) for p in self.points):
            raise InvalidProblemError(f"segment points must be two point names, got {self.points!r}")
        object.__setattr__(self, "points", tuple(self.points))
        object.__setattr__(self, "name", self.name or f"obstacle@{self.points[0]}-{self.points[1]}")

    def constraint(self, robot, theta: ca.SX) -> ca.SX:
        """The constraint value r(θ) (negative when the segment is clear) as a CasADi expression."""
        a, b = (robot.point(p, theta) for p in self.points)
        ab = b - a
        s = ca.fmin(ca.fmax(ca.dot(self.center - a, ab) / ca.fmax(ca.dot(ab, ab), 1e-12), 0), 1)
        d = a + s * ab - self.center
        return self.radius**2 - ca.dot(d, d)

    def check(self, robot) -> None:
        """Raise if the robot lacks a point, or the dimensions differ."""
        for p in self.points:
            robot.point(p, ca.SX.sym("theta", robot.n))
        if self.center.size != robot.dim:
            raise InvalidProblemError(
                f"{self.name}: center has {self.center.size} coordinates, robot points have {robot.dim}"
            )


CircleObstacle = SphereObstacle
"""Alias of :class:`SphereObstacle` for planar problems."""
