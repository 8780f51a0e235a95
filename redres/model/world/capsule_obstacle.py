"""A capsule fixed in the world: a bar, a pipe, a post."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ... import _checks
from .drawing import Drawing, capsule_outline, capsule_wire
from .geometry import capsule_capsule_distance
from .obstacle import Solid

__all__ = ["CapsuleObstacle"]


@dataclass(frozen=True, eq=False)
class CapsuleObstacle(Solid):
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
        return capsule_capsule_distance(self.a, self.b, self.radius, a, b, radius)

    def drawing(self, dim: int) -> Drawing:
        """Its wireframe in 3-D (:func:`~redres.model.world.drawing.capsule_wire`), its outline in 2-D."""
        if dim == 3:
            return Drawing("capsule obstacle", lines=tuple(capsule_wire(self.a, self.b, self.radius)))
        return Drawing("capsule obstacle", faces=(capsule_outline(self.a, self.b, self.radius),))
