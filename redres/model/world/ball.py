r"""A ball (a disc in 2-D) that the robot stays out of: its link capsules, or a robot point or segment.

One obstacle, :class:`BallObstacle`, with what of the robot it keeps out:

- the robot's capsules (all, or ``links=``): one pair per capsule, the signed distance
  :func:`~redres.model.world.geometry.sphere_capsule_distance`, as for every :class:`Solid`;
- one named robot point (``point=``), the paper's obstacle r₇ (eq. 38): with d the distance of
  the point from the center, the penetration R − d and the residual r = R² − d², the paper's
  distance measure (``obstacle_penalty="paper"``);
- the segment between two robot points (``points=``, a link without a capsule): the same with d
  the distance of the segment's point nearest the center (continuously differentiable in θ: the
  minimum over the segment of a convex function with a unique minimizer).

``SphereObstacle``, ``CircleObstacle`` and ``SegmentObstacle`` (redres < 0.5) make the same
obstacle with a DeprecationWarning.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ... import _checks
from ...exceptions import InvalidProblemError
from .drawing import Drawing
from .geometry import sphere_capsule_distance
from .obstacle import Solid

__all__ = ["BallObstacle", "CircleObstacle", "SegmentObstacle", "SphereObstacle"]


@dataclass(frozen=True, eq=False)
class BallObstacle(Solid):
    """A ball (a disc in 2-D) that the robot's capsules, or one robot point or segment, stay out of.

    Args:
        center: Center, shape (dim,) [length units].
        radius: Radius > 0 [length units].
        links: Names of the capsules it applies to; None: all of them.
        name: A label for reports (default ``"ball"``).
        point: A robot point (a name from ``robot.point_names``) kept out instead of the
            capsules: the paper's obstacle, measured R² − d² with ``obstacle_penalty="paper"``.
        points: The two robot points of a segment kept out instead, e.g. ``("joint2", "joint3")``.
    """

    center: Sequence[float]
    radius: float
    links: tuple[str, ...] | None = None
    name: str = "ball"
    point: str | None = field(default=None, kw_only=True, repr=False)
    points: tuple[str, str] | None = field(default=None, kw_only=True, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "center", _checks.vector("ball center", self.center))
        object.__setattr__(self, "radius", _checks.positive("ball radius", self.radius))
        given = [k for k in ("links", "point", "points") if getattr(self, k) is not None]
        if len(given) > 1:
            raise InvalidProblemError(
                f"{self.name}: a ball keeps out the capsules (links=), one point (point=) or one "
                f"segment (points=), not {' and '.join(given)}"
            )
        if self.point is not None and not isinstance(self.point, str):
            raise InvalidProblemError(f"obstacle point must be a point name, got {self.point!r}")
        if self.points is not None:
            if len(self.points) != 2 or not all(isinstance(p, str) for p in self.points):
                raise InvalidProblemError(f"segment points must be two point names, got {self.points!r}")
            object.__setattr__(self, "points", tuple(self.points))
        self._set_links(self.links)

    @property
    def robot_points(self) -> tuple[str, ...]:
        """The robot point or the segment's two ends the ball keeps out; () against the capsules."""
        if self.point is not None:
            return (self.point,)
        return () if self.points is None else tuple(self.points)

    @property
    def paper_measure(self) -> bool:
        """Whether the residual is the paper's R² − d²: against a robot point or segment."""
        return bool(self.robot_points)

    @property
    def acts_on(self) -> str:
        """``"on <point>"``, ``"on <a>-<b>"`` or, against the capsules, as for every solid."""
        pts = self.robot_points
        return f"on {'-'.join(pts)}" if pts else super().acts_on

    def distance(self, a, b, radius):
        return sphere_capsule_distance(self.center, self.radius, a, b, radius)

    def drawing(self, dim: int) -> Drawing:
        """A round ball: a disc in 2-D, a wire sphere in 3-D."""
        return Drawing("ball", ball=(np.asarray(self.center, float), float(self.radius)))

    def _offset(self, robot, theta):
        """The vector from the center to the robot's point (or its segment's point nearest the center)."""
        if self.point is not None:
            return robot.point(self.point, theta) - self.center
        a, b = (robot.point(p, theta) for p in self.robot_points)
        ab = b - a
        s = ca.fmin(ca.fmax(ca.dot(self.center - a, ab) / ca.fmax(ca.dot(ab, ab), 1e-12), 0), 1)
        return a + s * ab - self.center

    def residual(self, robot, theta, capsules=()):
        """Against a point or segment: the paper's distance measure (eq. 38), R² − d² [length
        units²], negative when clear (against the capsules there is none: see :class:`Solid`)."""
        if not self.paper_measure:
            return super().residual(robot, theta, capsules)
        d = self._offset(robot, theta)
        return self.radius**2 - ca.dot(d, d)

    def penetration(self, robot, theta, capsules=()):
        """R − d [length units] against a point or segment, else −d of every capsule."""
        if not self.paper_measure:
            return super().penetration(robot, theta, capsules)
        d = self._offset(robot, theta)
        return self.radius - ca.sqrt(ca.dot(d, d))

    def pair_names(self, robot, capsules=()) -> tuple[str, ...]:
        """One row against a point or segment (its :attr:`location`), else one per capsule."""
        return (self.location,) if self.paper_measure else super().pair_names(robot, capsules)

    def check(self, robot) -> None:
        """Against a point or segment: raise if the robot lacks a point, or the dimensions differ."""
        if not self.paper_measure:
            return super().check(robot)
        th = ca.SX.sym("theta", robot.n)
        for p in self.robot_points:
            robot.point(p, th)  # raises UnknownPointError
        if len(self.center) != robot.dim:
            raise InvalidProblemError(
                f"{self.name}: center has {len(self.center)} coordinates, robot points have {robot.dim}"
            )

    def description(self) -> str:
        """The ball's entry in :meth:`Problem.describe <redres.Problem.describe>` (and so in the
        problem's fingerprint): against a point or segment the spelling of redres 0.4, which named
        them ``SphereObstacle`` and ``SegmentObstacle``, so that the files and kernel caches of
        those problems stay theirs."""
        if self.point is not None:
            c = np.round(self.center, 6).tolist()
            return f"SphereObstacle(center={c}, radius={self.radius}, point={self.point!r})"
        if self.points is not None:
            return (
                f"SegmentObstacle(center={self.center!r}, radius={self.radius!r}, points={self.points!r}, "
                f"name={self.name!r})"
            )
        return repr(self)

    def __repr__(self) -> str:
        c = np.round(self.center, 6).tolist()
        if self.paper_measure:
            where = f"point={self.point!r}" if self.point is not None else f"points={self.points!r}"
            return f"BallObstacle(center={c}, radius={self.radius}, {where}, name={self.name!r})"
        # the dataclass's own spelling (redres 0.4's, kept in Problem.describe and fingerprints)
        fields = f"center={self.center!r}, radius={self.radius!r}, links={self.links!r}, name={self.name!r}"
        return f"BallObstacle({fields})"


def _deprecated(old: str, new: str) -> None:
    warnings.warn(f"{old} is now {new}", DeprecationWarning, stacklevel=3)


def SphereObstacle(center, radius, point: str = "ee", name: str = "") -> BallObstacle:
    """Deprecated (redres < 0.5): ``BallObstacle(center, radius, point=point)``, a ball that the
    robot point ``point`` stays out of (default name ``"obstacle@<point>"``)."""
    _deprecated("SphereObstacle(center, radius, point)", "BallObstacle(center, radius, point=point)")
    return BallObstacle(center, radius, name=name or f"obstacle@{point}", point=point)


def CircleObstacle(center, radius, point: str = "ee", name: str = "") -> BallObstacle:
    """Deprecated (redres < 0.5): the planar name of ``BallObstacle(center, radius, point=point)``."""
    _deprecated("CircleObstacle(center, radius, point)", "BallObstacle(center, radius, point=point)")
    return BallObstacle(center, radius, name=name or f"obstacle@{point}", point=point)


def SegmentObstacle(
    center, radius, points: tuple[str, str] = ("joint1", "ee"), name: str = ""
) -> BallObstacle:
    """Deprecated (redres < 0.5): ``BallObstacle(center, radius, points=points)``, a ball that the
    segment between two robot points stays out of (default name ``"obstacle@<a>-<b>"``)."""
    _deprecated("SegmentObstacle(center, radius, points)", "BallObstacle(center, radius, points=points)")
    pts = tuple(points)
    label = name or (f"obstacle@{pts[0]}-{pts[1]}" if len(pts) == 2 else "obstacle")
    return BallObstacle(center, radius, name=label, points=pts)  # type: ignore[arg-type]
