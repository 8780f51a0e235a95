"""A solid oriented box: a crate, a machine's housing."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import product

import numpy as np

from ... import _checks
from ...exceptions import InvalidProblemError
from .drawing import Drawing
from .geometry import capsule_box_distance
from .obstacle import Solid

__all__ = ["BoxObstacle", "box_corners", "box_faces"]


@dataclass(frozen=True, eq=False)
class BoxObstacle(Solid):
    """A solid oriented box that the robot's capsules must stay out of.

    Args:
        center: Center, shape (dim,) [length units].
        half_extents: Half its size along its own axes, shape (dim,), >= 0 [length units].
        rotation: Its axes in the base frame (columns), shape (dim, dim), orthonormal; None:
            aligned with the base frame.
        links: Names of the capsules it applies to; None: all of them.
        name: A label for reports (default ``"box"``).
    """

    center: Sequence[float]
    half_extents: Sequence[float]
    rotation: Sequence[Sequence[float]] | None = None
    links: tuple[str, ...] | None = None
    name: str = "box"

    def __post_init__(self):
        c = _checks.vector("box center", self.center)
        h = _checks.vector("box half_extents", self.half_extents, c.size)
        if np.any(h < 0):
            raise InvalidProblemError(f"box half_extents must be >= 0, got {h.tolist()}")
        R = np.eye(c.size) if self.rotation is None else np.asarray(self.rotation, float)
        if R.shape != (c.size, c.size) or not np.allclose(R.T @ R, np.eye(c.size), atol=1e-9):
            raise InvalidProblemError(f"box rotation must be an orthonormal {c.size}x{c.size} matrix")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "half_extents", h)
        object.__setattr__(self, "rotation", _checks.frozen(R.copy()))
        self._set_links(self.links)

    def distance(self, a, b, radius):
        return capsule_box_distance(a, b, radius, self.center, self.rotation, self.half_extents)

    def drawing(self, dim: int) -> Drawing:
        """Its six faces in 3-D, its outline in 2-D (:func:`box_faces`)."""
        return Drawing("box", faces=tuple(box_faces(self)))


def box_corners(box: BoxObstacle) -> np.ndarray:
    """The box's 2^dim corners ``center + R·(±h)``, shape (2^dim, dim), in binary sign order."""
    h = np.asarray(box.half_extents, float)
    signs = np.array(list(product((-1.0, 1.0), repeat=h.size)))
    return np.asarray(box.center, float) + (signs * h) @ np.asarray(box.rotation, float).T


def box_faces(box: BoxObstacle) -> list[np.ndarray]:
    """3-D: the six faces, each its four corners in order (4, 3); 2-D: the outline (one (4, 2))."""
    c = box_corners(box)
    if c.shape[1] == 2:
        return [c[[0, 1, 3, 2]]]
    faces = []
    for axis in range(3):
        for side in (0, 1):
            idx = [i for i in range(8) if (i >> (2 - axis)) & 1 == side]  # bit of this axis's sign
            faces.append(c[idx][[0, 1, 3, 2]])
    return faces
