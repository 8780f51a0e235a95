"""The public signed distances of :mod:`redres.model.world.geometry`: arguments checked, SX written
out, MX a call of a cached SX Function, numbers a float."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from ....exceptions import InvalidProblemError
from .exact import (
    ROTATION_TOLERANCE,
    Distance,
    capsule_box,
    capsule_capsule,
    capsule_halfspace,
    point_box,
    point_halfspace,
    point_segment,
    segment_box,
    segment_halfspace,
    segment_segment,
    segment_sphere,
    sphere_box,
    sphere_capsule,
    sphere_halfspace,
    sphere_sphere,
)

# ---------------------------------------------------------------------------------------------
# Dispatch: shapes, checks, numeric evaluation

VectorLike = np.ndarray | Sequence[float] | ca.DM | ca.SX | ca.MX
ScalarLike = float | ca.DM | ca.SX | ca.MX
MatrixLike = np.ndarray | Sequence[Sequence[float]] | ca.DM | ca.SX | ca.MX

# argument kinds: "point" any vector, "normal" a nonzero vector, "extents" a vector >= 0,
# "radius" a scalar >= 0, "scalar" any scalar, "rotation" an orthogonal (n, n) matrix or None
_Spec = tuple[tuple[str, str], ...]
_FUNCTIONS: dict[tuple[str, int], ca.Function] = {}
_VECTORS = ("point", "normal", "extents")


def checked_numbers(name: str, label: str, value) -> np.ndarray:
    if isinstance(value, ca.DM):
        value = value.full()
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidProblemError(f"{name}: {label} must be numbers, got {value!r}") from e
    if not np.all(np.isfinite(a)):
        raise InvalidProblemError(f"{name}: {label} must be finite, got {a.tolist()}")
    return a


def _dimension(name: str, spec: _Spec, args: tuple) -> int:
    label, value = next((lab, v) for (lab, kind), v in zip(spec, args, strict=True) if kind == "point")
    size = value.numel() if isinstance(value, (ca.SX, ca.MX, ca.DM)) else np.size(value)
    if size not in (2, 3):
        raise InvalidProblemError(f"{name}: {label} must have 2 or 3 coordinates, got {size}")
    return int(size)


def _symbolic_argument(name: str, label: str, kind: str, value: ca.SX | ca.MX, n: int):
    shape = value.shape
    if kind in _VECTORS:
        if value.numel() != n or min(shape) != 1:
            raise InvalidProblemError(f"{name}: {label} must be a vector of {n} coordinates, got {shape}")
        return ca.reshape(value, n, 1)
    if kind == "rotation":
        if shape != (n, n):
            raise InvalidProblemError(f"{name}: {label} must be ({n}, {n}), got {shape}")
        return value
    if shape != (1, 1):
        raise InvalidProblemError(f"{name}: {label} must be a scalar, got shape {shape}")
    return value


def _numeric_argument(name: str, label: str, kind: str, value, n: int) -> np.ndarray | float:
    if kind == "rotation":
        r = np.eye(n) if value is None else checked_numbers(name, label, value)
        if r.shape != (n, n):
            raise InvalidProblemError(f"{name}: {label} must be ({n}, {n}), got {r.shape}")
        if not np.allclose(r.T @ r, np.eye(n), rtol=0, atol=ROTATION_TOLERANCE):
            raise InvalidProblemError(f"{name}: {label} must be orthogonal (RᵀR = I), got {r.tolist()}")
        return r
    a = checked_numbers(name, label, value)
    if kind in _VECTORS:
        if a.size != n or a.ndim > 2 or (a.ndim == 2 and min(a.shape) != 1):
            raise InvalidProblemError(f"{name}: {label} must be a vector of {n} coordinates, got {a.shape}")
        a = a.reshape(n, 1)
        if kind == "normal" and not np.any(a):
            raise InvalidProblemError(f"{name}: {label} must be nonzero")
        with np.errstate(over="ignore", under="ignore"):
            square = float(np.sum(a * a))
        if kind == "normal" and not np.finfo(float).tiny <= square < np.inf:
            raise InvalidProblemError(
                f"{name}: {label} {a.ravel().tolist()} is nonzero but its squared length "
                f"{'overflows' if np.max(np.abs(a)) > 1 else 'underflows'}: divide it (and the offset) by "
                f"its largest entry, {float(np.max(np.abs(a))):g}"
            )
        if kind == "extents" and np.any(a < 0):
            raise InvalidProblemError(f"{name}: {label} must be >= 0, got {a.ravel().tolist()}")
        return a
    if a.size != 1:
        raise InvalidProblemError(f"{name}: {label} must be a scalar, got shape {a.shape}")
    x = float(a.reshape(-1)[0])
    if kind == "radius" and x < 0:
        raise InvalidProblemError(f"{name}: {label} must be >= 0, got {x}")
    return x


def _function(name: str, impl: Callable, spec: _Spec, n: int) -> ca.Function:
    """The SX Function of ``impl`` for dimension n, built once."""
    key = (name, n)
    if key not in _FUNCTIONS:
        shapes = {"rotation": (n, n), "radius": (1, 1), "scalar": (1, 1)}
        syms = [ca.SX.sym(label, *shapes.get(kind, (n, 1))) for label, kind in spec]
        _FUNCTIONS[key] = ca.Function(name, syms, [impl(*syms)], [lab for lab, _ in spec], ["d"])
    return _FUNCTIONS[key]


def _evaluate(name: str, impl: Callable, spec: _Spec, args: tuple) -> Distance:
    """``impl`` on the arguments through its SX Function, built once per dimension: SX the
    Function's expression substituted (the same graph as written out, built in C++: 0.01 s for a
    capsule–box pair where writing it out in Python took 0.5 s), MX a call, numbers a float."""
    n = _dimension(name, spec, args)
    symbolic = [isinstance(v, (ca.SX, ca.MX)) for v in args]
    prepared = [
        _symbolic_argument(name, label, kind, v, n) if sym else _numeric_argument(name, label, kind, v, n)
        for (label, kind), v, sym in zip(spec, args, symbolic, strict=True)
    ]
    f = _function(name, impl, spec, n)
    if any(isinstance(v, ca.MX) for v in prepared):
        return f(*prepared)
    if any(symbolic):
        return f(*[v if isinstance(v, ca.SX) else ca.SX(v) for v in prepared])
    return float(f(*prepared))


# ---------------------------------------------------------------------------------------------
# Public distances

_P, _R, _S, _N, _H, _ROT = "point", "radius", "scalar", "normal", "extents", "rotation"


def point_segment_distance(p: VectorLike, a: VectorLike, b: VectorLike) -> Distance:
    """Distance from a point to a segment.

    The closest point is ``a + s (b − a)`` with the projection parameter s clamped to [0, 1]; a
    segment shorter than :data:`EPS` counts as the point ``a``. C¹ in all arguments except where
    the distance is 0 (guarded there: gradient 0).

    Args:
        p: The point, shape (n,) with n = 2 or 3 [length units].
        a: One end of the segment, shape (n,) [length units].
        b: The other end, shape (n,) [length units].

    Returns:
        The distance (>= 0) [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    return _evaluate("point_segment_distance", point_segment, (("p", _P), ("a", _P), ("b", _P)), (p, a, b))


def segment_segment_distance(a0: VectorLike, a1: VectorLike, b0: VectorLike, b1: VectorLike) -> Distance:
    """Distance between two segments (3-D or 2-D), exact for any relative position.

    The closest of five feasible point pairs: the four endpoints with their clamped projections on
    the other segment, and the closest points of the two lines with clamped parameters (left out
    when the directions are parallel, sine of the angle below 1e-10, where an endpoint pair is
    closest). Crossing segments give 0; zero-length segments are points.

    Smoothness: C¹ (and C² away from switches between pairs) wherever the closest pair is unique
    and the distance positive: its square is the minimum of a strictly convex quadratic over the
    unit square. Exactly parallel segments that overlap have a continuum of closest pairs: the
    distance is continuous there with a concave kink (turning either segment either way brings
    them closer), and the derivative returned is that of one endpoint pair. At distance 0 the
    guard gives gradient 0. The gradient with respect to each end has norm at most 1.

    Args:
        a0: First segment's start, shape (n,) with n = 2 or 3 [length units].
        a1: First segment's end, shape (n,) [length units].
        b0: Second segment's start, shape (n,) [length units].
        b1: Second segment's end, shape (n,) [length units].

    Returns:
        The distance (>= 0) [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("a0", _P), ("a1", _P), ("b0", _P), ("b1", _P))
    return _evaluate("segment_segment_distance", segment_segment, spec, (a0, a1, b0, b1))


def point_halfspace_distance(p: VectorLike, normal: VectorLike, offset: ScalarLike) -> Distance:
    """Signed distance of a point from the solid half-space ``{x : normal·x ≤ offset}``.

    ``(normal·p − offset)/|normal|``: exact (positive outside, minus the depth inside) and linear.

    Args:
        p: The point, shape (n,) with n = 2 or 3 [length units].
        normal: Outward normal of the solid side, shape (n,), nonzero (need not be unit).
        offset: The plane's offset: ``normal·x = offset`` on the plane [length units × |normal|].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("p", _P), ("normal", _N), ("offset", _S))
    return _evaluate("point_halfspace_distance", point_halfspace, spec, (p, normal, offset))


def segment_halfspace_distance(
    a: VectorLike, b: VectorLike, normal: VectorLike, offset: ScalarLike
) -> Distance:
    """Signed distance of a segment from the solid half-space ``{x : normal·x ≤ offset}``.

    The minimum over the two endpoints of their signed distances (the signed distance is linear
    along the segment): exact, positive when clear, and when penetrating minus the depth of the
    deepest endpoint, which is the exact penetration depth (the translation along the normal that
    separates). A segment parallel to the plane gives its exact distance; there the two endpoint
    values tie, and the distance has a concave kink in the segment's tilt (the exact one does).

    Args:
        a: One end, shape (n,) with n = 2 or 3 [length units].
        b: The other end, shape (n,) [length units].
        normal: Outward normal of the solid side, shape (n,), nonzero (need not be unit).
        offset: The plane's offset: ``normal·x = offset`` on the plane [length units × |normal|].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("a", _P), ("b", _P), ("normal", _N), ("offset", _S))
    return _evaluate("segment_halfspace_distance", segment_halfspace, spec, (a, b, normal, offset))


def point_box_distance(
    p: VectorLike, center: VectorLike, rotation: MatrixLike | None, half_extents: VectorLike
) -> Distance:
    r"""Signed distance of a point from a solid oriented box.

    In the box frame ``x = Rᵀ(p − center)``, with ``q = |x| − half_extents``: the Euclidean
    distance ``|max(q, 0)|`` outside and ``max_i q_i`` (minus the distance to the surface, the
    exact penetration depth) inside, written so that it has no guard notch at the faces.

    Smoothness: C¹ outside, across the faces and inside away from the medial planes; C⁰ at the
    box's edges and corners (the exact signed distance has a cone there; the derivative returned is
    finite) and on the medial planes inside (where the nearest face changes).

    Args:
        p: The point, shape (n,) with n = 2 or 3 [length units].
        center: The box's center, shape (n,) [length units].
        rotation: World-from-box rotation, shape (n, n), orthogonal (its columns are the box's
            axes in the world frame); ``None`` for an axis-aligned box.
        half_extents: Half the box's side lengths along its axes, shape (n,), >= 0 [length units].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("p", _P), ("center", _P), ("rotation", _ROT), ("half_extents", _H))
    return _evaluate("point_box_distance", point_box, spec, (p, center, rotation, half_extents))


def segment_box_distance(
    a: VectorLike, b: VectorLike, center: VectorLike, rotation: MatrixLike | None, half_extents: VectorLike
) -> Distance:
    r"""Signed distance of a segment from a solid oriented box, exact (no iteration).

    The minimum along the segment of the point–box signed distance: positive outside (the
    Euclidean distance between segment and box), 0 when touching, and once the segment enters the
    box minus the depth of its deepest point (that point's distance to the surface). That depth is
    a lower bound of the penetration depth (the length of the shortest translation that separates
    them: it must at least move the deepest point out).

    Method: along the segment the signed distance is convex; outside it is the root of a C¹
    piecewise quadratic in the parameter s, inside minus a concave piecewise linear depth, so its
    minimum over [0, 1] is at an end, at a stationary point of one quadratic piece, or where two
    linear pieces meet: 43 candidate parameters in 3-D (16 in 2-D), each clamped to [0, 1] and
    each a point of the segment, so the smallest of their signed distances is exact. Pieces
    perpendicular to the segment (to 1e-10) have no stationary point of their own; the ends then
    stand in for them, within 1e-10 times the segment's length. The candidates are compared, the
    closest consistent one is written again and only that is differentiated (see the module's
    notes): its gradient is the exact one where the distance is smooth and a one-sided one at a
    kink, of norm at most 1 per end.

    Smoothness: continuous everywhere. Clear of the box: C¹ where the closest points are unique
    (C² away from switches between pieces), with concave kinks where they are not (a segment
    parallel to a face over it). Penetrating: piecewise smooth, with kinks where the deepest point
    changes the pair of faces it is nearest to. At distance 0 around an edge or corner the exact
    distance has a cone, rounded off by the guard over ~1e-10. The derivatives are finite
    everywhere, including a segment on a face or an edge, through the center, along a diagonal,
    or of zero length.

    Args:
        a: One end, shape (n,) with n = 2 or 3 [length units].
        b: The other end, shape (n,) [length units].
        center: The box's center, shape (n,) [length units].
        rotation: World-from-box rotation, shape (n, n), orthogonal; ``None`` for axis-aligned.
        half_extents: Half the box's side lengths, shape (n,), >= 0 [length units].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("a", _P), ("b", _P), ("center", _P), ("rotation", _ROT), ("half_extents", _H))
    return _evaluate("segment_box_distance", segment_box, spec, (a, b, center, rotation, half_extents))


def sphere_sphere_distance(c0: VectorLike, r0: ScalarLike, c1: VectorLike, r1: ScalarLike) -> Distance:
    """Signed distance between two spheres: ``|c1 − c0| − r0 − r1`` (exact, also when overlapping).

    Args:
        c0: First center, shape (n,) with n = 2 or 3 [length units].
        r0: First radius, >= 0 [length units].
        c1: Second center, shape (n,) [length units].
        r1: Second radius, >= 0 [length units].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("c0", _P), ("r0", _R), ("c1", _P), ("r1", _R))
    return _evaluate("sphere_sphere_distance", sphere_sphere, spec, (c0, r0, c1, r1))


def segment_sphere_distance(a: VectorLike, b: VectorLike, center: VectorLike, radius: ScalarLike) -> Distance:
    """Signed distance of a segment from a sphere: point–segment distance minus the radius.

    Exact; when negative it is minus the exact penetration depth of the segment's closest point.

    Args:
        a: One end, shape (n,) with n = 2 or 3 [length units].
        b: The other end, shape (n,) [length units].
        center: The sphere's center, shape (n,) [length units].
        radius: The sphere's radius, >= 0 [length units].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("a", _P), ("b", _P), ("center", _P), ("radius", _R))
    return _evaluate("segment_sphere_distance", segment_sphere, spec, (a, b, center, radius))


def sphere_capsule_distance(
    center: VectorLike, radius: ScalarLike, a: VectorLike, b: VectorLike, capsule_radius: ScalarLike
) -> Distance:
    """Signed distance between a sphere and a capsule: point–segment distance minus both radii.

    Exact, and when negative minus the exact penetration depth (while the center is off the core).

    Args:
        center: The sphere's center, shape (n,) with n = 2 or 3 [length units].
        radius: The sphere's radius, >= 0 [length units].
        a: One end of the capsule's core segment, shape (n,) [length units].
        b: The other end, shape (n,) [length units].
        capsule_radius: The capsule's radius, >= 0 [length units].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("center", _P), ("radius", _R), ("a", _P), ("b", _P), ("capsule_radius", _R))
    return _evaluate("sphere_capsule_distance", sphere_capsule, spec, (center, radius, a, b, capsule_radius))


def capsule_capsule_distance(
    a0: VectorLike, a1: VectorLike, ra: ScalarLike, b0: VectorLike, b1: VectorLike, rb: ScalarLike
) -> Distance:
    """Signed distance between two capsules: segment–segment distance minus both radii.

    Positive: the exact distance. Negative: in 3-D minus the exact penetration depth (the shortest
    separating translation is ``ra + rb −`` the core distance, also when the cores cross); in 2-D
    the same while the cores do not cross (crossing cores need more). Smoothness as
    :func:`segment_segment_distance`.

    Args:
        a0: First core's start, shape (n,) with n = 2 or 3 [length units].
        a1: First core's end, shape (n,) [length units].
        ra: First radius, >= 0 [length units].
        b0: Second core's start, shape (n,) [length units].
        b1: Second core's end, shape (n,) [length units].
        rb: Second radius, >= 0 [length units].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("a0", _P), ("a1", _P), ("ra", _R), ("b0", _P), ("b1", _P), ("rb", _R))
    return _evaluate("capsule_capsule_distance", capsule_capsule, spec, (a0, a1, ra, b0, b1, rb))


def sphere_halfspace_distance(
    center: VectorLike, radius: ScalarLike, normal: VectorLike, offset: ScalarLike
) -> Distance:
    """Signed distance of a sphere from the solid half-space ``{x : normal·x ≤ offset}``.

    Exact, including the penetration depth.

    Args:
        center: The sphere's center, shape (n,) with n = 2 or 3 [length units].
        radius: The sphere's radius, >= 0 [length units].
        normal: Outward normal of the solid side, shape (n,), nonzero (need not be unit).
        offset: The plane's offset: ``normal·x = offset`` on the plane [length units × |normal|].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("center", _P), ("radius", _R), ("normal", _N), ("offset", _S))
    return _evaluate("sphere_halfspace_distance", sphere_halfspace, spec, (center, radius, normal, offset))


def capsule_halfspace_distance(
    a: VectorLike, b: VectorLike, radius: ScalarLike, normal: VectorLike, offset: ScalarLike
) -> Distance:
    """Signed distance of a capsule from the solid half-space ``{x : normal·x ≤ offset}``.

    :func:`segment_halfspace_distance` minus the radius: exact, including the penetration depth;
    a capsule lying on the plane edge-on (core parallel to it at height ``radius``) gives 0.

    Args:
        a: One end of the core, shape (n,) with n = 2 or 3 [length units].
        b: The other end, shape (n,) [length units].
        radius: The capsule's radius, >= 0 [length units].
        normal: Outward normal of the solid side, shape (n,), nonzero (need not be unit).
        offset: The plane's offset: ``normal·x = offset`` on the plane [length units × |normal|].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("a", _P), ("b", _P), ("radius", _R), ("normal", _N), ("offset", _S))
    return _evaluate("capsule_halfspace_distance", capsule_halfspace, spec, (a, b, radius, normal, offset))


def sphere_box_distance(
    c: VectorLike,
    radius: ScalarLike,
    center: VectorLike,
    rotation: MatrixLike | None,
    half_extents: VectorLike,
) -> Distance:
    """Signed distance of a sphere from a solid oriented box: :func:`point_box_distance` − radius.

    Exact when positive, and when negative minus the exact penetration depth.

    Args:
        c: The sphere's center, shape (n,) with n = 2 or 3 [length units].
        radius: The sphere's radius, >= 0 [length units].
        center: The box's center, shape (n,) [length units].
        rotation: World-from-box rotation, shape (n, n), orthogonal; ``None`` for axis-aligned.
        half_extents: Half the box's side lengths, shape (n,), >= 0 [length units].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("c", _P), ("radius", _R), ("center", _P), ("rotation", _ROT), ("half_extents", _H))
    return _evaluate("sphere_box_distance", sphere_box, spec, (c, radius, center, rotation, half_extents))


def capsule_box_distance(
    a: VectorLike,
    b: VectorLike,
    radius: ScalarLike,
    center: VectorLike,
    rotation: MatrixLike | None,
    half_extents: VectorLike,
) -> Distance:
    """Signed distance of a capsule from a solid oriented box: :func:`segment_box_distance` − radius.

    Exact when positive; when negative, minus the exact penetration depth while the core is
    outside the box (the shortest separating translation is the radius minus the core's
    distance), and a lower bound of it once the core enters (see :func:`segment_box_distance`).

    Args:
        a: One end of the core, shape (n,) with n = 2 or 3 [length units].
        b: The other end, shape (n,) [length units].
        radius: The capsule's radius, >= 0 [length units].
        center: The box's center, shape (n,) [length units].
        rotation: World-from-box rotation, shape (n, n), orthogonal; ``None`` for axis-aligned.
        half_extents: Half the box's side lengths, shape (n,), >= 0 [length units].

    Returns:
        The signed distance [length units]: a float for numeric inputs, else a 1×1 SX/MX.
    """
    spec = (("a", _P), ("b", _P), ("radius", _R), ("center", _P), ("rotation", _ROT), ("half_extents", _H))
    args = (a, b, radius, center, rotation, half_extents)
    return _evaluate("capsule_box_distance", capsule_box, spec, args)
