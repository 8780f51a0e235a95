r"""What an obstacle is: a named state constraint that measures itself, and the solids of the work cell.

Every obstacle gives two numbers of a pose θ, both CasADi expressions (and numbers on numbers),
one row per *pair* (the obstacle with a part of the robot):

- :meth:`Obstacle.penetration`: the penetration depth [length units]: > 0 inside, <= 0 when
  clear. The verdict (:mod:`redres.results.verdict`), :meth:`Solution.violations
  <redres.Solution.violations>` and the plots report this, under the obstacle's name.
- :meth:`Obstacle.residual`: the residual r(θ) of the penalty (eq. 12), r <= 0 when clear, for
  the obstacles that define the paper's distance measure (eq. 38), r = R² − d², in squared
  length units (``obstacle_penalty="paper"``); it is positive exactly where the penetration is.

A :class:`Solid` is a volume of the world that the robot's link capsules (all, or the ones
named) stay out of: one pair per capsule, each one signed distance d in length units
(:mod:`redres.model.world.geometry`), its penetration −d.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import casadi as ca

from ..._casadi import function_hash
from ...exceptions import InvalidProblemError
from .capsule import Capsule

__all__ = ["Obstacle", "Solid"]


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


class Solid(Obstacle):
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
