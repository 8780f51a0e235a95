"""The work cell's geometry as the figures draw it: plain numpy vertices, no matplotlib.

:mod:`redres.reports.plot` turns these into artists; the vertices are exact points of the
volumes, so a test (or a user) can check a figure against the model:

- a half-space's plane, limited to the scene (:func:`plane_patch`): the rectangle, in the plane,
  around the scene's points projected onto it (2-D: the segment of the line);
- a box's corners and faces (:func:`box_corners`, :func:`box_faces`; 2-D: its outline);
- a capsule's outline (:func:`capsule_outline`: the stadium in a plane through its core) and, in
  3-D, its wireframe (:func:`capsule_wire`: two such outlines and rings at the ends and the
  middle), every vertex at the radius from the core.
"""

from __future__ import annotations

from itertools import product

import numpy as np

from ..model.world import BoxObstacle, Capsule, CapsuleObstacle, Obstacle

__all__ = [
    "bounded_span",
    "box_corners",
    "box_faces",
    "capsule_ends",
    "capsule_outline",
    "capsule_wire",
    "plane_patch",
]

#: Vertices per full turn of a drawn circle or capsule cap.
ARC_POINTS = 24


def _unit_normals(u: np.ndarray) -> tuple[np.ndarray, ...]:
    """Unit vectors orthogonal to the unit ``u`` and to each other: one in 2-D, two in 3-D."""
    if u.size == 2:
        return (np.array([-u[1], u[0]]),)
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    w1 = np.cross(u, helper)
    w1 /= np.linalg.norm(w1)
    return w1, np.cross(u, w1)


def _axis(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The unit direction a → b (the first base axis for a ball, a == b)."""
    d = b - a
    length = float(np.linalg.norm(d))
    return d / length if length > 1e-12 else np.eye(a.size)[0]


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
    tangents = np.array(_unit_normals(n))  # (dim - 1, dim)
    coords = (points - base) @ tangents.T  # in-plane coordinates, (k, dim - 1)
    lo, hi = coords.min(axis=0), coords.max(axis=0)
    pad = margin * max(float((hi - lo).max()), 1e-2)
    lo, hi = lo - pad, hi + pad
    if n.size == 2:
        return base + np.array([[lo[0]], [hi[0]]]) * tangents[0]
    corners = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1])]
    return np.array([base + s * tangents[0] + t * tangents[1] for s, t in corners])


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
            quad = c[idx]
            faces.append(quad[[0, 1, 3, 2]])
    return faces


def capsule_outline(a, b, radius: float, across=None) -> np.ndarray:
    """The capsule's outline in the plane of its core and ``across`` (2-D: the plane itself).

    Args:
        a, b: The core's ends, shape (dim,).
        radius: The radius [length units].
        across: A unit direction orthogonal to the core (3-D); default the first normal.

    Returns:
        A closed polyline, shape (k, dim): the cap around b, the cap around a, back to the start;
        every vertex is at ``radius`` from the core segment.
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    u = _axis(a, b)
    w = _unit_normals(u)[0] if across is None else np.asarray(across, float)
    half = ARC_POINTS // 2 + 1
    phi_b = np.linspace(np.pi / 2, -np.pi / 2, half)
    phi_a = np.linspace(-np.pi / 2, -3 * np.pi / 2, half)
    cap_b = b + radius * (np.cos(phi_b)[:, None] * u + np.sin(phi_b)[:, None] * w)
    cap_a = a + radius * (np.cos(phi_a)[:, None] * u + np.sin(phi_a)[:, None] * w)
    return np.vstack([cap_b, cap_a, cap_b[:1]])


def capsule_wire(a, b, radius: float) -> list[np.ndarray]:
    """A 3-D capsule as five closed polylines: its outlines in two orthogonal planes through the
    core, and the rings of the cylinder at both ends and the middle (each (k, 3), every vertex at
    ``radius`` from the core)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    w1, w2 = _unit_normals(_axis(a, b))
    phi = np.linspace(0, 2 * np.pi, ARC_POINTS + 1)[:, None]
    ring = radius * (np.cos(phi) * w1 + np.sin(phi) * w2)
    return [
        capsule_outline(a, b, radius, w1),
        capsule_outline(a, b, radius, w2),
        *(c + ring for c in (a, (a + b) / 2, b)),
    ]


def capsule_ends(robot, capsule: Capsule, theta) -> tuple[np.ndarray, np.ndarray]:
    """The core's two ends of a robot capsule at the pose θ, each shape (dim,) [length units]."""
    a, b = capsule.ends(robot, np.asarray(theta, float))
    return np.asarray(a, float).ravel(), np.asarray(b, float).ravel()


def bounded_span(ob: Obstacle, dim: int) -> np.ndarray | None:
    """Points that bound an obstacle (shape (k, dim)), or None for an unbounded or drawn-nowhere one
    (a half-space, the self-collision pairs)."""
    if isinstance(ob, BoxObstacle):
        return box_corners(ob)[:, :dim]
    if isinstance(ob, CapsuleObstacle):
        ends = np.array([ob.a, ob.b], float)[:, :dim]
        return np.vstack([ends - ob.radius, ends + ob.radius])
    if hasattr(ob, "center") and hasattr(ob, "radius"):  # balls, spheres, discs
        c = np.asarray(ob.center, float)[:dim]
        return np.array([c - ob.radius, c + ob.radius])
    return None
