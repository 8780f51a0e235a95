"""The robot's link volumes: capsules, each the segment between two of the robot's named points
with a radius, given by the user (``Problem(capsules=...)``) or read from a URDF's ``<collision>``
primitives (``SerialChain.from_urdf(..., collision=True)``, the robot's ``capsules``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from ... import _checks
from ...exceptions import InvalidProblemError

__all__ = ["Capsule", "capsules_of"]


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
