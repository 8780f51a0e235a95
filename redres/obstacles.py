"""Obstacles and their distance measures, as state inequality constraints r(θ) <= 0 (eq. 8)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import _checks
from .exceptions import InvalidProblemError

__all__ = ["CircleObstacle", "SphereObstacle"]


@dataclass(frozen=True, eq=False)
class SphereObstacle:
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


CircleObstacle = SphereObstacle
"""Alias of :class:`SphereObstacle` for planar problems."""
