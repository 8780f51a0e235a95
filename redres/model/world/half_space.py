"""The solid side of a plane: a table top, a wall, a floor."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ... import _checks
from .drawing import Drawing
from .geometry import capsule_halfspace_distance
from .obstacle import Solid

__all__ = ["HalfSpaceObstacle"]


@dataclass(frozen=True, eq=False)
class HalfSpaceObstacle(Solid):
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
        unit, largest, rest = _checks.direction("half-space normal", self.normal)
        offset = _checks.scalar("half-space offset", self.offset) / largest / rest
        object.__setattr__(self, "normal", unit)
        object.__setattr__(self, "offset", offset)
        self._set_links(self.links)

    def distance(self, a, b, radius):
        return capsule_halfspace_distance(a, b, radius, self.normal, self.offset)

    def drawing(self, dim: int) -> Drawing:
        """Its plane, unbounded: a figure draws the part of it under the scene."""
        return Drawing("half-space", plane=(np.asarray(self.normal, float), float(self.offset)))
