"""What a figure draws of an obstacle, as plain numpy vertices (no matplotlib here).

Every obstacle gives its :class:`Drawing` (:meth:`Obstacle.drawing
<redres.model.world.obstacle.Obstacle.drawing>`): filled polygons, polylines, a round ball or an
unbounded plane, in the robot's dimension. :mod:`redres.reports.plot` draws any of them the same
way, whatever the shape; the vertices are exact points of the volume, so that a test (or a user)
can check a figure against the model. The outlines here are shared by the shapes and the figures:
a capsule's stadium in a plane through its core (:func:`capsule_outline`) and its 3-D wireframe
(:func:`capsule_wire`), every vertex at the radius from the core.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ARC_POINTS", "Drawing", "capsule_outline", "capsule_wire", "unit_normals"]

#: Vertices per full turn of a drawn circle or capsule cap.
ARC_POINTS = 24


@dataclass(frozen=True)
class Drawing:
    """What a figure draws of an obstacle, in the robot's dimension ``dim`` (2 or 3).

    Attributes:
        kind: The shape's name, which the figure gives its artists (their ``gid``), e.g. ``"box"``;
            None for a drawing of nothing.
        faces: Filled polygons, each shape (k, dim), its vertices in order round it: a solid's
            faces in 3-D, its outline in 2-D.
        lines: Polylines, each shape (k, dim): a wireframe.
        ball: ``(center (dim,), radius)`` of a ball drawn round (a disc in 2-D, a wire sphere in
            3-D), or None.
        plane: ``(normal (dim,), offset)`` of an unbounded plane ``normal·x = offset``, drawn over
            the part of it under the scene (:func:`redres.reports.scene.plane_patch`), or None.
    """

    kind: str | None = None
    faces: tuple[np.ndarray, ...] = ()
    lines: tuple[np.ndarray, ...] = ()
    ball: tuple[np.ndarray, float] | None = None
    plane: tuple[np.ndarray, float] | None = None

    @property
    def bounds(self) -> np.ndarray | None:
        """Points that bound what is drawn, shape (k, dim); None for a plane alone or nothing."""
        parts = [np.asarray(v, float) for v in (*self.faces, *self.lines)]
        if self.ball is not None:
            c, r = np.asarray(self.ball[0], float), float(self.ball[1])
            parts += [np.array([c - r, c + r])]
        return np.vstack(parts) if parts else None


def unit_normals(u: np.ndarray) -> tuple[np.ndarray, ...]:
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
    w = unit_normals(u)[0] if across is None else np.asarray(across, float)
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
    w1, w2 = unit_normals(_axis(a, b))
    phi = np.linspace(0, 2 * np.pi, ARC_POINTS + 1)[:, None]
    ring = radius * (np.cos(phi) * w1 + np.sin(phi) * w2)
    return [
        capsule_outline(a, b, radius, w1),
        capsule_outline(a, b, radius, w2),
        *(c + ring for c in (a, (a + b) / 2, b)),
    ]
