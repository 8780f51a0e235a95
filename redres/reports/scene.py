"""The scene of a figure in plain numpy vertices, no matplotlib: what is drawn around the obstacles.

Each obstacle says what it looks like (:meth:`Obstacle.drawing
<redres.model.world.obstacle.Obstacle.drawing>`: polygons, polylines, a ball or a plane);
:mod:`redres.reports.plot` turns those into artists. Here is what depends on the scene or on a
pose rather than on one obstacle:

- a plane limited to the scene (:func:`plane_patch`): the rectangle, in the plane, around the
  scene's points projected onto it (2-D: the segment of the line);
- a robot capsule's core at a pose (:func:`capsule_ends`).
"""

from __future__ import annotations

import numpy as np

from ..model.world import Capsule
from ..model.world.drawing import unit_normals

__all__ = ["capsule_ends", "plane_patch"]


def plane_patch(normal, offset: float, points: np.ndarray, margin: float = 0.1) -> np.ndarray:
    """The part of the plane ``normal·x = offset`` under the scene, as its corner vertices.

    Args:
        normal: The plane's unit normal, shape (dim,).
        offset: Its offset [length units].
        points: The scene's points, shape (k, dim); their projections onto the plane span the patch.
        margin: Added on every side, a fraction of the largest in-plane range (at least 1e-3).

    Returns:
        3-D: the rectangle's four corners in order, shape (4, 3); 2-D: the segment's two ends,
        shape (2, 2). Every vertex v has ``normal·v = offset``.
    """
    n = np.asarray(normal, float)
    points = np.asarray(points, float).reshape(-1, n.size)
    base = offset * n
    tangents = np.array(unit_normals(n))  # (dim - 1, dim)
    coords = (points - base) @ tangents.T  # in-plane coordinates, (k, dim - 1)
    lo, hi = coords.min(axis=0), coords.max(axis=0)
    pad = margin * max(float((hi - lo).max()), 1e-2)
    lo, hi = lo - pad, hi + pad
    if n.size == 2:
        return base + np.array([[lo[0]], [hi[0]]]) * tangents[0]
    corners = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
    return np.array([base + s * tangents[0] + t * tangents[1] for s, t in corners])


def capsule_ends(robot, capsule: Capsule, theta) -> tuple[np.ndarray, np.ndarray]:
    """The core's two ends of a robot capsule at the pose θ, each shape (dim,) [length units]."""
    a, b = capsule.ends(robot, np.asarray(theta, float))
    return np.asarray(a, float).ravel(), np.asarray(b, float).ravel()
