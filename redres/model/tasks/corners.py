r"""Straight segments between waypoints joined by C² quintic blends (numpy geometry for paths).

At a corner C between the edges from P (incoming) and to Q (outgoing), with unit directions
e_in = (C − P)/|C − P| and e_out = (Q − C)/|Q − C|, the blend leaves the incoming edge at
A = C − r e_in and joins the outgoing one at B = C + r e_out (r is ``blend_radius``). Outside
the blends the path *is* the polyline. The blend is the quintic Bézier curve with control points

    A,  A + 0.3 r e_in,  A + 0.6 r e_in,  B − 0.6 r e_out,  B − 0.3 r e_out,  B:

three on each edge, so at A and B its tangent is along the edge and its second derivative is
zero. The path is therefore C² (position, tangent and curvature continuous: the curvature
rises from 0 on the edge to its largest inside the blend and falls back to 0), and timed at
constant speed its acceleration is continuous; only the jerk jumps, where a blend meets an
edge. (A circular arc through A and B would be C¹: its curvature, so the task acceleration
v²/ρ, jumps at both ends.) The price is a higher peak curvature than that arc's (radius
ρ = r / tan(θ/2) for a turn by θ): measured 1.17 times at θ = 90°, at most 1.52 times for
θ <= 120°, 2.9 times at 150° (the factor 0.3 minimizes it near 90°). The Bézier polygon lies
in the triangle A, C, B, so the blend does too (within r of the corner); the curve is
symmetric, and its middle, C + 17 r (e_out − e_in)/64, passes 0.376 r from a right-angle
corner.

Each blend is stored as two halves (split at its middle), so a waypoint's time is the start of
a piece: the middle of its blend, or an open path's first or last point. Pieces are polynomials
of degree 5 in a parameter σ (a line: p(σ) = start + e σ, σ ∈ [0, length]; a half blend:
σ ∈ [0, 0.75 r], with |dp/dσ| = 1 where it meets an edge).
"""

from __future__ import annotations

from math import comb

import numpy as np

from ... import _checks
from ...exceptions import InvalidProblemError

__all__ = ["blended_polyline"]

#: Power-basis coefficients of the quintic Bernstein polynomials: B_i(u) = Σ_j _BERNSTEIN[j, i] u^j.
_BERNSTEIN = np.array(
    [
        [comb(5, i) * comb(5 - i, j - i) * (-1) ** (j - i) if j >= i else 0 for i in range(6)]
        for j in range(6)
    ],
    dtype=float,
)


def _shift(c: np.ndarray, s: float) -> np.ndarray:
    """Coefficients (6, d) of p(σ + s) from those of p(σ) (Taylor shift)."""
    out = np.zeros_like(c)
    for j in range(6):
        for i in range(j, 6):
            out[j] += comb(i, j) * s ** (i - j) * c[i]
    return out


def _blend(A: np.ndarray, C: np.ndarray, B: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray]:
    """The two halves (6, d) each of the blend A → B about the corner C, in σ ∈ [0, 0.75 r]."""
    e_in, e_out = (C - A) / r, (B - C) / r
    ctrl = np.stack([A, A + 0.3 * r * e_in, A + 0.6 * r * e_in, B - 0.6 * r * e_out, B - 0.3 * r * e_out, B])
    h = 1.5 * r  # |dp/dσ| = 5 · 0.3 r / h = 1 at both ends
    c = (_BERNSTEIN @ ctrl) / h ** np.arange(6)[:, None]
    return c, _shift(c, h / 2)


def _line(start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, float]:
    length = float(np.linalg.norm(end - start))
    c = np.zeros((6, start.size))
    c[0], c[1] = start, (end - start) / length
    return c, length


def _radius(points: np.ndarray, closed: bool, blend_radius) -> float:
    """The validated radius: > 0, and the blends at both ends of every edge fit on it."""
    if blend_radius is None:
        raise InvalidProblemError("corners='blend' needs blend_radius (> 0, in length units)")
    r = _checks.scalar("blend_radius", blend_radius, minimum=0, strict=True)
    K = len(points)
    Y = np.vstack([points, points[:1]]) if closed else points
    edges = np.linalg.norm(np.diff(Y, axis=0), axis=1)
    ends = np.full(edges.size, 2.0)  # blended corners at the ends of each edge
    if not closed:
        ends[0] -= 1
        ends[-1] -= 1
    room = np.where(ends > 0, edges / np.maximum(ends, 1), np.inf)
    k = int(np.argmin(room))
    if r > room[k] * (1 + 1e-12):
        what = "half of the edge" if ends[k] == 2 else "the edge"
        raise InvalidProblemError(
            f"blend_radius {r:g} is too large: it must be at most {what} from waypoint {k} to "
            f"{(k + 1) % K} (length {edges[k]:.6g}), i.e. <= {room[k]:.6g}, so that the blends at "
            "its ends do not overlap"
        )
    return r


def blended_polyline(points: np.ndarray, closed: bool, blend_radius) -> tuple:
    """The pieces of the polyline through ``points`` with every corner blended.

    Args:
        points: Waypoints, shape (K, d), consecutive ones distinct (validated by the caller).
        closed: A loop (every waypoint is a corner; the path starts at the middle of the blend
            at waypoint 0) or an open path (corners at waypoints 1 … K−2).
        blend_radius: r > 0 [length units], at most half of each edge between two corners (all
            of an open path's first or last edge).

    Returns:
        ``(coefs, h, marks, labels)``: the pieces' coefficients (n, 6, d) and parameter ranges
        (n,); the index of the piece at whose start each waypoint's time falls (K entries, and n
        at the end: the return of a loop, the last point of an open path); and a phrase naming
        each piece for messages.

    Raises:
        InvalidProblemError: blend_radius missing, not > 0, or too large for an edge.
    """
    r = _radius(points, closed, blend_radius)
    K = len(points)
    corners = range(K) if closed else range(1, K - 1)
    ends = {}  # corner i -> (A, B, first half, second half)
    for i in corners:
        P, C, Q = points[i - 1], points[i], points[(i + 1) % K]
        e_in, e_out = (C - P) / np.linalg.norm(C - P), (Q - C) / np.linalg.norm(Q - C)
        A, B = C - r * e_in, C + r * e_out
        ends[i] = (A, B, *_blend(A, C, B, r))
    pieces, h, labels, marks = [], [], [], []

    def add(c, length, label):
        pieces.append(c)
        h.append(length)
        labels.append(label)

    for k in range(K if closed else K - 1):
        j = (k + 1) % K
        marks.append(len(pieces))
        start = points[k]
        if k in ends:
            add(ends[k][3], 0.75 * r, f"in the blend at waypoint {k}")
            start = ends[k][1]
        end = ends[j][0] if j in ends else points[j]
        if np.linalg.norm(end - start) > 1e-12 * max(1.0, float(np.abs(points).max())):
            add(*_line(start, end), f"between waypoints {k} and {j}")
        if j in ends:
            add(ends[j][2], 0.75 * r, f"in the blend at waypoint {j}")
    marks.append(len(pieces))
    return np.stack(pieces), np.array(h), np.array(marks), labels
