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

from collections.abc import Sequence

import casadi as ca
import numpy as np

from ..._casadi import function_hash
from ...exceptions import InvalidProblemError
from .capsule import Capsule
from .drawing import Drawing

__all__ = ["Obstacle", "Solid"]


class Obstacle:
    """Base of the obstacles: a named state constraint that measures itself.

    A subclass defines :meth:`penetration` (the depth [length units], <= 0 when clear, one row per
    pair), :meth:`drawing` (what a figure draws of it) and, for an obstacle against robot points,
    :attr:`robot_points`; one that defines the paper's distance measure also :meth:`residual`
    (with :attr:`paper_measure` True). It may refine :meth:`check` and :meth:`pair_names`.

    Attributes:
        name: A label for reports.
    """

    name: str

    @property
    def robot_points(self) -> tuple[str, ...]:
        """The names of the robot points the obstacle keeps out (one point, or a link's two ends);
        () for an obstacle against the robot's capsules."""
        return ()

    @property
    def location(self) -> str:
        """What of the robot it concerns, for reports: ``"point ee"`` or ``"segment joint2-joint3"``."""
        pts = self.robot_points
        return f"point {pts[0]}" if len(pts) == 1 else f"segment {'-'.join(pts)}"

    @property
    def acts_on(self) -> str:
        """What of the robot it keeps out, for a figure's legend: ``"on ee"``, ``"on joint2-joint3"``."""
        return f"on {'-'.join(self.robot_points)}"

    def pair_names(self, robot, capsules=()) -> tuple[str, ...]:
        """One name per row of :meth:`penetration` (a pair of the obstacle with a part of the robot);
        one row, :attr:`location`, for an obstacle against a point or a segment."""
        return (self.location,)

    @property
    def paper_measure(self) -> bool:
        """Whether :meth:`residual` is the paper's distance measure R² − d² (``obstacle_penalty="paper"``)."""
        return False

    def residual(self, robot, theta, capsules=()):
        """The penalty residual r(θ) (<= 0 when clear) as a CasADi expression of ``theta``, one row
        per pair, for an obstacle with the paper's distance measure (:attr:`paper_measure`).

        Raises:
            InvalidProblemError: The obstacle has none (use ``obstacle_penalty="depth"``).
        """
        raise InvalidProblemError(
            f"{self.name}: the paper's distance measure R² − d² is defined for balls against robot "
            "points only; use obstacle_penalty='depth'"
        )

    def penetration(self, robot, theta, capsules=()):  # pragma: no cover - interface
        """The penetration depth [length units] (<= 0 when clear) as a CasADi expression of
        ``theta``, one row per pair (``capsules``: the problem's link capsules, for obstacles that
        act on them)."""
        raise NotImplementedError

    def drawing(self, dim: int) -> Drawing:
        """What a figure draws of the obstacle (:class:`~redres.model.world.drawing.Drawing`).

        Args:
            dim: The robot's dimension, 2 or 3.

        Raises:
            NotImplementedError: The obstacle's class defines no drawing: a figure refuses it
                rather than guess a shape.
        """
        kind = type(self).__name__
        raise NotImplementedError(
            f"{kind} {self.name!r} has no drawing: define {kind}.drawing(dim) returning a "
            "redres.model.world.Drawing (an empty Drawing() draws nothing)"
        )

    def check(self, robot) -> None:
        """Raise if the robot lacks one of :attr:`robot_points`."""
        th = ca.SX.sym("theta", robot.n)
        for p in self.robot_points:
            robot.point(p, th)  # raises UnknownPointError

    def fingerprint(self, robot, capsules=()) -> str:
        """A content hash of what the cost depends on, on ``robot``, and of the name: the residual
        r(θ) of an obstacle with the paper's measure, else the penetration of its pairs."""
        th = ca.SX.sym("theta", robot.n)
        if self.paper_measure:
            return function_hash(ca.Function("r", [th], [self.residual(robot, th)]), self.name)
        return function_hash(ca.Function("d", [th], [self.penetration(robot, th, capsules)]), self.name)

    def description(self) -> str:
        """The obstacle's entry in :meth:`Problem.describe <redres.Problem.describe>` (and so in the
        problem's fingerprint): its ``repr``."""
        return repr(self)


class Solid(Obstacle):
    """A volume of the world that the robot's capsules (all, or ``links``) stay out of: one pair per
    capsule, its penetration minus the signed distance of the capsule from the volume.

    A shape is one subclass (a frozen dataclass with ``links`` and ``name`` fields): its
    :meth:`distance` to a capsule, its :meth:`drawing`, its name (the default of ``name``).
    """

    links: tuple[str, ...] | None

    def check(self, robot) -> None:
        """Raise if the shape's vectors (its center, normal, axis, extents) have another number of
        coordinates than the robot's points (a 3-D half-space on a planar arm, say)."""
        super().check(robot)
        for field, value in vars(self).items():
            if isinstance(value, np.ndarray) and value.ndim == 1 and value.size != robot.dim:
                raise InvalidProblemError(
                    f"{self.name}: its {field} has {value.size} coordinates, the robot's points have "
                    f"{robot.dim}: give it {robot.dim}-D vectors (or a shape made in {robot.dim}-D)"
                    + (" (a planar arm's world is its plane)" if robot.dim == 2 else "")
                )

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
        """The signed distance [length units] of a capsule (core a–b, radius) from the volume:
        positive when clear, minus a penetration depth when they overlap; a CasADi expression for
        symbolic ends (smooth enough for IPOPT), a float for numbers."""
        raise NotImplementedError

    @property
    def acts_on(self) -> str:
        """``"against all capsules"`` or ``"against <the capsules named>"``, for a figure's legend."""
        return f"against {'all capsules' if self.links is None else ', '.join(self.links)}"

    def penetration(self, robot, theta, capsules: Sequence[Capsule] = ()):
        """−d of every pair (> 0 inside) [length units], shape (pairs,)."""
        caps = self.applies_to(capsules)
        if not caps:
            raise InvalidProblemError(
                f"{self.name} keeps the robot's capsules out, but the problem has none: give "
                "Problem(capsules=[rr.Capsule(...)]) or read them from the URDF (collision=True)"
            )
        return ca.vertcat(*[-self.distance(*c.ends(robot, theta), c.radius) for c in caps])

    def _set_links(self, links) -> None:
        if links is not None:
            if isinstance(links, str) or not all(isinstance(k, str) for k in links):
                raise InvalidProblemError(f"{self.name}: links must be capsule names, got {links!r}")
            links = tuple(links)
        object.__setattr__(self, "links", links)
