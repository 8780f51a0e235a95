r"""Signed distances between the primitives of a robot work cell, as CasADi expressions.

A work cell is modelled with four primitives: **spheres** (a center and a radius), **capsules**
(a segment between two points and a radius: robot links, also a sphere as a zero-length
capsule), **half-spaces** (a table or a wall, the solid side ``{x : n·x ≤ offset}``) and
**boxes** (oriented: a center, a rotation and half-extents). Each function here gives one signed
distance between two of them, in the length units of its arguments:

- positive when the two are clear (the Euclidean distance between them);
- zero when they touch;
- negative when they overlap: minus a penetration depth (see each function for which one).

Inputs and outputs
    Points are vectors of shape (3,) or (2,) (numpy arrays, lists, ``ca.DM``, or CasADi
    ``SX``/``MX`` of shape (n, 1) or (1, n)); every vector of one call has the same dimension,
    2 or 3, and a rotation is (n, n). When any input is symbolic the result is a 1×1 expression
    of that type (``SX`` inputs give the expression written out, with numeric obstacle data folded
    in as constants, ready to be differentiated inside an NLP; ``MX`` inputs give a call of a
    cached ``SX`` Function). When every input is numeric the result is a ``float``, evaluated by
    the same cached Function. To evaluate many configurations, build a ``ca.Function`` of ``SX``
    symbols once and ``.map`` it. Numeric inputs are checked (finite, radii and half-extents
    >= 0, a nonzero normal, an orthogonal rotation: :class:`~redres.exceptions.InvalidProblemError`
    otherwise); symbolic ones only for their shapes.

Guards
    A Euclidean norm is not differentiable at 0, and a closest-point parameter is undefined for a
    zero-length segment or for parallel segments. Everything here stays finite, with finite first
    and second derivatives, at every configuration (the tests check zero-length, coincident,
    parallel, collinear, crossing and touching segments, points and segments on a box's faces,
    edges and corners, and segments through its center):

    - a distance that can reach 0 is ``sqrt(x + EPS²) − EPS`` of its square ``x``: exactly 0
      where it is 0, never more than :data:`EPS` = 1e-12 below the exact value, with gradient 0
      there (where the unsigned distance has a cone) and curvature ~1/EPS within ~EPS of it;
    - a segment shorter than :data:`EPS` is a point (its closest-point parameter is 0);
    - two directions whose angle has a sine below ``sqrt(PARALLEL)`` = 1e-10 are parallel: the
      closest pair is then taken among the segments' ends, which changes the value by at most
      1e-10 times the segments' lengths (similarly a segment perpendicular, to 1e-10, to a box
      axis);
    - a division by a quantity that can vanish is taken only where the quantity is clear of 0
      (an ``if_else`` whose other branch is the constant 0, of derivative 0), never through a tiny
      denominator, so that no derivative is amplified by 1/EPS.

Method: exact distances, chosen candidates
    Each segment distance is exact (no iteration). The closest points are among a fixed, small set
    of *candidates*: 5 pairs for two segments (an end of one with its projection on the other,
    or the two lines' closest points); for a segment and a box, 43 points of the segment in 3-D
    (16 in 2-D): its ends, the stationary points of the pieces of its piecewise-quadratic squared
    distance outside the box, and the meeting points of the pieces of its piecewise-linear depth
    inside. Every candidate is a point (pair) of the sets, so its distance is an upper bound of
    the exact one, and the exact minimizer is among them: the smallest is the exact distance (to
    rounding; the tests compare 1e-9 against dense sampling, the observed error is ~1e-12, the
    ``EPS`` guard). The value is therefore continuous everywhere.

    The candidates are only *compared*; the closest one is then written once more, with the
    constants that define it (which ends, which pieces) chosen by the comparison, and that one
    expression is what is differentiated. At a tie between candidates the first consistent one is
    taken (see :func:`segment_box_distance`), so the derivative is always that of one candidate
    that is exact on one side: the gradient with respect to each point does not exceed 1 in norm,
    as for the exact distances, which are 1-Lipschitz in each point (the tests check it at ties
    too). The one exception is within ~1e-10 of a box's edge or corner, where the guard rounds
    the cone off and the gradient's norm can reach ~1.05.

Smoothness
    Where the exact distance is differentiable the derivative is the exact derivative (the active
    candidate touches the exact distance from above), and where one structure is active over an
    open set (closest points on a face, an edge, an end ...) the expression *is* the exact
    distance there, so its Hessian is exact too. The non-smooth places are those of the exact
    distance itself, where the derivative returned is a one-sided one (or, where a ``fmin`` or
    ``fmax`` ties, the average of two: an element of the generalized gradient):

    - distance 0 between two cores (crossing segments, a point on a segment): the unsigned
      distance has a cone there; the ``EPS`` guard rounds it off (gradient 0);
    - several closest pairs at once (overlapping parallel segments, a segment parallel to a
      half-space's plane, a segment parallel to a box face over it): a concave kink (the minimum
      of smooth functions; tilting either way brings the sets closer), value continuous;
    - a box's edges and corners, where the signed distance of a point is C⁰ (a cone outside),
      and its medial planes inside, where the nearest face changes (a convex kink); outside a
      box, on its faces and across them, the point–box signed distance is C¹ (the formula has no
      guard notch at the faces).

    Near parallel segments whose lines' closest points lie on both (at angle φ, distance δ), the
    closest pair slides fast along the segments: the distance has curvature ~δ/φ², and its
    gradient carries a rounding error ~1e-16·δ/φ² (1e-7 for δ = 0.1 and φ = 1e-5): that is the
    conditioning of the problem in double precision (the value stays exact to ~1e-12).

Cost
    ``ca.Function(...).n_instructions()`` (casadi 3.8) of the value / its gradient / the upper
    triangle of its Hessian, with respect to the robot points (the segments' ends), the obstacle
    fixed: in 3-D point–segment 54 / 129 / 890, segment–segment 332 / 741 / 5871,
    segment–half-space 6 / 14 / 4, point–box 60 / 135 / 367, segment–box 2991 / 3363 / 5915
    (about the same with the box's data symbolic); in 2-D 40 / 93 / 466, 255 / 467 / 2517,
    6 / 12 / 4, 37 / 85 / 201 and 926 / 1170 / 2307. A capsule or sphere adds one subtraction.

Functions
    :func:`point_segment_distance`, :func:`segment_segment_distance`,
    :func:`point_halfspace_distance`, :func:`segment_halfspace_distance`,
    :func:`point_box_distance`, :func:`segment_box_distance` (core distances), and the distances
    with radii: :func:`sphere_sphere_distance`, :func:`segment_sphere_distance`,
    :func:`sphere_capsule_distance`, :func:`capsule_capsule_distance`,
    :func:`sphere_halfspace_distance`, :func:`capsule_halfspace_distance`,
    :func:`sphere_box_distance`, :func:`capsule_box_distance`. :func:`enclosing_capsule` fits a
    capsule around a URDF collision primitive (numpy).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import reduce
from itertools import combinations, product
from typing import Any, TypeVar

import casadi as ca
import numpy as np

from .exceptions import InvalidProblemError

__all__ = [
    "EPS",
    "PARALLEL",
    "capsule_box_distance",
    "capsule_capsule_distance",
    "capsule_halfspace_distance",
    "enclosing_capsule",
    "point_box_distance",
    "point_halfspace_distance",
    "point_segment_distance",
    "segment_box_distance",
    "segment_halfspace_distance",
    "segment_segment_distance",
    "segment_sphere_distance",
    "sphere_box_distance",
    "sphere_capsule_distance",
    "sphere_halfspace_distance",
    "sphere_sphere_distance",
]

EPS = 1e-12
"""Length guard [length units]: norms are ``sqrt(x + EPS²) − EPS``, shorter segments are points."""

PARALLEL = 1e-20
"""Squared sine of the angle below which two directions are treated as parallel."""

Symbolic = TypeVar("Symbolic", ca.SX, ca.MX)
Distance = Any
"""What the distance functions return: ``float`` for numeric inputs, else a 1×1 SX or MX."""

_ROTATION_TOLERANCE = 1e-9


# ---------------------------------------------------------------------------------------------
# Elementary pieces (on SX column vectors; also valid on MX)


def _clamp01(x: Symbolic) -> Symbolic:
    """x clamped to [0, 1] (derivative 1/2 where x is exactly 0 or 1: for compared values)."""
    return ca.fmin(ca.fmax(x, 0), 1)


def _clamp01_strict(x: Symbolic) -> Symbolic:
    """x clamped to [0, 1], with derivative 0 where x is exactly 0 or 1 (for a chosen parameter).

    At a parameter exactly on a bound the chosen point is the end, as for :func:`_clamp01` in value,
    but the derivative is that of the end, not half of the unclamped parameter's.
    """
    return ca.if_else(x <= 0, 0, ca.if_else(x >= 1, 1, x))


def _maximum(values: Sequence[Symbolic]) -> Symbolic:
    return reduce(ca.fmax, values)


def _root(square: Symbolic) -> Symbolic:
    """A distance from its square, guarded at 0: ``sqrt(x + EPS²) − EPS``."""
    return ca.sqrt(square + EPS**2) - EPS


def _ratio(num: Symbolic, den: Symbolic, ok: Symbolic) -> Symbolic:
    """``num/den`` where ``ok``, else 0 with derivative 0 (for ``den >= 0``).

    Where not ``ok`` the division is by ``den + 1``, so that neither branch nor its derivative is
    ever infinite or NaN.
    """
    return ca.if_else(ok, num / (den + ca.logic_not(ok)), 0)


def _select(values: Sequence[Symbolic], choices: Sequence[tuple]) -> tuple[Symbolic, tuple]:
    """The smallest value and its choice (the first among ties).

    The values are only compared: no derivative goes through the comparisons, only through the
    chosen entries, so that a distance is then evaluated (and differentiated) once, at the chosen
    point.
    """
    best, chosen = values[0], choices[0]
    for value, choice in zip(values[1:], choices[1:], strict=True):
        better = value < best
        best = ca.fmin(value, best)
        chosen = tuple(ca.if_else(better, c, old) for c, old in zip(choice, chosen, strict=True))
    return best, chosen


def _cross(u: Symbolic, v: Symbolic) -> Symbolic:
    """The cross product (3-D) or the scalar u_x v_y − u_y v_x (2-D)."""
    if u.numel() == 2:
        return u[0] * v[1] - u[1] * v[0]
    return ca.cross(u, v)


def _projection(p: Symbolic, a: Symbolic, d: Symbolic) -> Symbolic:
    """The parameter s in [0, 1] of the point of the segment ``a + s d`` closest to ``p``."""
    dd = ca.dot(d, d)
    return _clamp01(_ratio(ca.dot(p - a, d), dd, dd > EPS**2))


def _segment_segment_sq(a0: Symbolic, d1: Symbolic, b0: Symbolic, d2: Symbolic) -> Symbolic:
    """Squared distance between the segments ``a0 + s d1`` and ``b0 + t d2``, s, t in [0, 1].

    The closest of five feasible pairs (s, t): an end of one segment (s or t fixed at 0 or 1) with
    its clamped projection on the other, or the closest points of the two lines with their
    parameters clamped. The minimum over the unit square of the convex quadratic
    ``|r + s d1 − t d2|²`` (``r = a0 − b0``) is either interior (the lines' pair) or on the
    square's boundary (an end involved), so one candidate is exact. Parallel directions (sine of
    the angle below ``sqrt(PARALLEL)``) leave the lines' pair out; the ends then hold a closest
    pair. The lines' parameters are written with cross products (Binet–Cauchy),
    ``s = n·(d2×r)/|n|²``, ``t = n·(d1×r)/|n|²`` with ``n = d1×d2``, which lose less precision
    near parallel than ``(B F − C E)/(A E − B²)``.

    Each pair is one formula of its flags (s free?, t free?, the fixed s, the fixed t); the flags
    of the closest are chosen, then the pair is written again with them, so that derivatives go
    through one pair.
    """
    r = a0 - b0
    aa, bb, ee = ca.dot(d1, d1), ca.dot(d1, d2), ca.dot(d2, d2)
    cc, ff = ca.dot(d1, r), ca.dot(d2, r)
    n = _cross(d1, d2)
    nn = ca.dot(n, n)
    skew = nn > PARALLEL * aa * ee
    s_lines = _ratio(ca.dot(n, _cross(d2, r)), nn, skew)
    t_lines = _ratio(ca.dot(n, _cross(d1, r)), nn, skew)

    def gap(flags, clamp):
        s_free, t_free, s_fixed, t_fixed = flags
        s_only = clamp(_ratio(t_fixed * bb - cc, aa, aa > EPS**2))  # t fixed: b's end on a
        t_only = clamp(_ratio(s_fixed * bb + ff, ee, ee > EPS**2))  # s fixed: a's end on b
        both = s_free * t_free
        s = both * clamp(s_lines) + (s_free - both) * s_only + (1 - s_free) * s_fixed
        t = both * clamp(t_lines) + (t_free - both) * t_only + (1 - t_free) * t_fixed
        return r + s * d1 - t * d2

    pairs = [(0, 1, 0, 0), (0, 1, 1, 0), (1, 0, 0, 0), (1, 0, 0, 1), (1, 1, 0, 0)]
    squares = [ca.dot(g, g) for g in (gap(flags, _clamp01) for flags in pairs)]
    squares[-1] = ca.if_else(skew, squares[-1], squares[0])
    g = gap(_select(squares, pairs)[1], _clamp01_strict)
    return ca.dot(g, g)


def _box_signed(p: Symbolic, h: Symbolic) -> Symbolic:
    """Signed distance of ``p`` (box frame) from the box ``|x_i| ≤ h_i``; see :func:`_box_parts`."""
    return _box_parts(p, h)[0]


def _box_parts(p: Symbolic, h: Symbolic) -> tuple[Symbolic, Symbolic]:
    r"""The signed distance of ``p`` (box frame) from the box ``|x_i| ≤ h_i``, and ``max_i q_i``.

    With ``q = |p| − h``, ``m = max_i q_i``, ``v = max(q, 0)`` and ``m⁺ = max(m, 0)``:
    ``m + (|v|² − m⁺²)/(sqrt(|v|² + EPS²) + m⁺)``, which is ``|v|`` outside and ``m`` inside.
    The second term vanishes identically on and near a face (one positive ``q_i``), so there is
    no guard notch at faces; at an edge or a corner its derivative is 0 and finite.
    """
    q = ca.fabs(p) - h
    m = _maximum([q[i] for i in range(q.numel())])
    v = ca.fmax(q, 0)
    m_plus = ca.fmax(m, 0)
    vv = ca.dot(v, v)
    return m + (vv - m_plus * m_plus) / (ca.sqrt(vv + EPS**2) + m_plus), m


def _box_frame(x: Symbolic, center: Symbolic, rotation: Symbolic) -> Symbolic:
    return ca.mtimes(rotation.T, x - center)


# ---------------------------------------------------------------------------------------------
# Core distances (implementations on SX)


def _point_segment(p, a, b):
    d = b - a
    gap = p - a - _projection(p, a, d) * d
    return _root(ca.dot(gap, gap))


def _segment_segment(a0, a1, b0, b1):
    return _root(_segment_segment_sq(a0, a1 - a0, b0, b1 - b0))


def _point_halfspace(p, normal, offset):
    return (ca.dot(normal, p) - offset) / ca.sqrt(ca.dot(normal, normal))


def _segment_halfspace(a, b, normal, offset):
    return (ca.fmin(ca.dot(normal, a), ca.dot(normal, b)) - offset) / ca.sqrt(ca.dot(normal, normal))


def _point_box(p, center, rotation, half_extents):
    return _box_signed(_box_frame(p, center, rotation), half_extents)


def _outside_parameter(code: Sequence, da: list, dh: list, dd: list, threshold: Symbolic, clamp: Callable):
    """The stationary parameter of the outside piece with sides ``code``, clamped to [0, 1].

    ``code[i]`` is σ_i = ±1 on the axes where the point is beyond a face and 0 elsewhere; the
    piece's squared distance ``Σ_code (a_i + s d_i − σ_i h_i)²`` is stationary at
    ``s = Σ (σ_i d_i h_i − d_i a_i) / Σ d_i²`` over those axes (0 where that sum vanishes).
    """
    num = sum(c * dh_i - c * c * da_i for c, da_i, dh_i in zip(code, da, dh, strict=True))
    den = sum(c * c * dd_i for c, dd_i in zip(code, dd, strict=True))
    return clamp(_ratio(num, den, den > threshold))


def _unit(i, n: int) -> list:
    """The i-th unit vector: of ints for an int ``i``, of 0/1 expressions for a chosen ``i``."""
    return [int(i == k) for k in range(n)] if isinstance(i, int) else [i == k for k in range(n)]


def _inside_line(pair: tuple, a: Symbolic, d: Symbolic, h: Symbolic, threshold: Symbolic, clamp: Callable):
    """Where two of the depth's linear pieces ``h_i − σ (a_i + s d_i)`` meet, and the first there.

    For the pieces ``pair = (i, σ, j, τ)``, with ``α = σ e_i − τ e_j`` and ``β = e_j − e_i``, they
    meet at ``s = (β·h + α·a)/(α·d)``, clamped to [0, 1] (0 when they are parallel).

    Returns:
        ``(s, depth)``: the parameter and the first piece's value ``h_i − σ (a_i + s d_i)`` there.
    """
    i, si, j, sj = pair
    n = a.numel()
    ei, ej = _unit(i, n), _unit(j, n)
    alpha = [si * ei[k] - sj * ej[k] for k in range(n)]
    slope = -sum(alpha[k] * d[k] for k in range(n))
    num = sum((ej[k] - ei[k]) * h[k] + alpha[k] * a[k] for k in range(n)) * slope
    slope_sq = slope * slope
    s = clamp(_ratio(num, slope_sq, slope_sq > threshold))
    return s, sum(ei[k] * (h[k] - si * (a[k] + s * d[k])) for k in range(n))


def _same_sign(pair: tuple, d: Symbolic) -> Symbolic:
    """``min(|m_i|, |m_j|)`` when the two pieces' slopes ``m = −σ d_i`` in s have one sign, else 0.

    Two pieces that both rise (or both fall) do not bound the depth's maximum where they meet.
    """
    i, si, j, sj = pair
    mi, mj = -si * d[i], -sj * d[j]
    return ca.fmax(ca.fmin(mi, mj), 0) + ca.fmax(-ca.fmax(mi, mj), 0)


def _segment_box_box_frame(a: Symbolic, d: Symbolic, h: Symbolic) -> Symbolic:
    """Signed distance of the segment ``a + s d`` (box frame) from the box ``|x_i| ≤ h_i``.

    The signed distance along the segment is convex. Outside, its square
    ``Σ max(|a_i + s d_i| − h_i, 0)²`` is C¹ and piecewise quadratic, each piece fixed by the axes
    where the point is beyond a face and on which side (3ⁿ − 1 codes), with a stationary point
    :func:`_outside_parameter`. Inside, it is minus the depth ``min_i (h_i − |a_i + s d_i|)``,
    the minimum of 2n linear functions, concave, so it is largest at an end or where two of them
    meet (n(2n − 1) pairs, :func:`_inside_line`). Its minimum over [0, 1] is at one of these
    3ⁿ + n(2n − 1) + 1 parameters (43 in 3-D, 16 in 2-D).

    The candidates are compared by their signed distance plus a *consistency* term, 0 where the
    candidate's point lies in its own piece and positive elsewhere: for an outside piece how far
    the point is from the piece's region; for a meeting point how far the first piece's depth is
    above the least depth, plus how far the point is outside the box (the signed distance minus
    ``max_i q_i``), plus :func:`_same_sign` (two rising or two falling pieces do not bound the
    maximum). Each compared value is still an upper bound of the minimum, and a consistent
    candidate attains it, so the minimum is unchanged; ties go to a consistent candidate, in the
    order: meeting points, ends, outside pieces (whose guarded root has gradient 0 at distance 0).

    The chosen candidate is then written again as one formula whose coefficients (the code, or the
    pair) are the chosen constants, with the parameter clamped by :func:`_clamp01_strict`: at an
    outside piece its own distance ``sqrt(Σ_code (p_i − σ_i h_i)²)`` (stationary in s, so no
    derivative of the parameter enters), at a meeting point minus the first piece's depth (the
    exact local form of the distance there), at an end the signed distance of the end. So the
    derivatives are those of the exact distance where it is smooth and one-sided ones at a tie.
    """
    n = a.numel()
    da = [d[i] * a[i] for i in range(n)]
    dh = [d[i] * h[i] for i in range(n)]
    dd = [d[i] * d[i] for i in range(n)]
    threshold = PARALLEL * sum(dd)

    codes = [code for code in product((-1, 0, 1), repeat=n) if any(code)]
    values = []
    for code in codes:
        p = a + _outside_parameter(code, da, dh, dd, threshold, _clamp01) * d
        away = [ca.fmax(h[i] - c * p[i] if c else ca.fabs(p[i]) - h[i], 0) for i, c in enumerate(code)]
        values.append(_box_signed(p, h) + sum(away))
    best_out, code = _select(values, codes)
    p = a + _outside_parameter(code, da, dh, dd, threshold, _clamp01_strict) * d
    outside = _root(sum(c * c * (p[i] - c * h[i]) ** 2 for i, c in enumerate(code)))

    pieces = [(i, sign) for i in range(n) for sign in (1, -1)]
    pairs = [(i, si, j, sj) for (i, si), (j, sj) in combinations(pieces, 2)]
    values = []
    for pair in pairs:
        s, depth = _inside_line(pair, a, d, h, threshold, _clamp01)
        signed, m = _box_parts(a + s * d, h)
        values.append(signed + (depth + m) + (signed - m) + _same_sign(pair, d))
    best_in, pair = _select(values, pairs)
    inside = -_inside_line(pair, a, d, h, threshold, _clamp01_strict)[1]

    ends = [_box_signed(a, h), _box_signed(a + d, h)]
    return _select([best_in, *ends, best_out], [(inside,), *[(e,) for e in ends], (outside,)])[1][0]


def _segment_box(a, b, center, rotation, half_extents):
    return _segment_box_box_frame(_box_frame(a, center, rotation), ca.mtimes(rotation.T, b - a), half_extents)


# Distances with radii


def _sphere_sphere(c0, r0, c1, r1):
    w = c1 - c0
    return _root(ca.dot(w, w)) - r0 - r1


def _segment_sphere(a, b, center, radius):
    return _point_segment(center, a, b) - radius


def _sphere_capsule(center, radius, a, b, capsule_radius):
    return _point_segment(center, a, b) - radius - capsule_radius


def _capsule_capsule(a0, a1, ra, b0, b1, rb):
    return _segment_segment(a0, a1, b0, b1) - ra - rb


def _sphere_halfspace(center, radius, normal, offset):
    return _point_halfspace(center, normal, offset) - radius


def _capsule_halfspace(a, b, radius, normal, offset):
    return _segment_halfspace(a, b, normal, offset) - radius


def _sphere_box(c, radius, center, rotation, half_extents):
    return _point_box(c, center, rotation, half_extents) - radius


def _capsule_box(a, b, radius, center, rotation, half_extents):
    return _segment_box(a, b, center, rotation, half_extents) - radius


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


def _numbers(name: str, label: str, value) -> np.ndarray:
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
        r = np.eye(n) if value is None else _numbers(name, label, value)
        if r.shape != (n, n):
            raise InvalidProblemError(f"{name}: {label} must be ({n}, {n}), got {r.shape}")
        if not np.allclose(r.T @ r, np.eye(n), rtol=0, atol=_ROTATION_TOLERANCE):
            raise InvalidProblemError(f"{name}: {label} must be orthogonal (RᵀR = I), got {r.tolist()}")
        return r
    a = _numbers(name, label, value)
    if kind in _VECTORS:
        if a.size != n or a.ndim > 2 or (a.ndim == 2 and min(a.shape) != 1):
            raise InvalidProblemError(f"{name}: {label} must be a vector of {n} coordinates, got {a.shape}")
        a = a.reshape(n, 1)
        if kind == "normal" and not np.any(a):
            raise InvalidProblemError(f"{name}: {label} must be nonzero")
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
    """``impl`` on the arguments: SX written out, MX a Function call, numbers a float."""
    n = _dimension(name, spec, args)
    symbolic = [isinstance(v, (ca.SX, ca.MX)) for v in args]
    prepared = [
        _symbolic_argument(name, label, kind, v, n) if sym else _numeric_argument(name, label, kind, v, n)
        for (label, kind), v, sym in zip(spec, args, symbolic, strict=True)
    ]
    if any(isinstance(v, ca.MX) for v in prepared):
        return _function(name, impl, spec, n)(*prepared)
    if any(symbolic):
        return impl(*[v if isinstance(v, ca.SX) else ca.SX(v) for v in prepared])
    return float(_function(name, impl, spec, n)(*prepared))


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
    return _evaluate("point_segment_distance", _point_segment, (("p", _P), ("a", _P), ("b", _P)), (p, a, b))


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
    return _evaluate("segment_segment_distance", _segment_segment, spec, (a0, a1, b0, b1))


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
    return _evaluate("point_halfspace_distance", _point_halfspace, spec, (p, normal, offset))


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
    return _evaluate("segment_halfspace_distance", _segment_halfspace, spec, (a, b, normal, offset))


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
    return _evaluate("point_box_distance", _point_box, spec, (p, center, rotation, half_extents))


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
    return _evaluate("segment_box_distance", _segment_box, spec, (a, b, center, rotation, half_extents))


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
    return _evaluate("sphere_sphere_distance", _sphere_sphere, spec, (c0, r0, c1, r1))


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
    return _evaluate("segment_sphere_distance", _segment_sphere, spec, (a, b, center, radius))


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
    return _evaluate("sphere_capsule_distance", _sphere_capsule, spec, (center, radius, a, b, capsule_radius))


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
    return _evaluate("capsule_capsule_distance", _capsule_capsule, spec, (a0, a1, ra, b0, b1, rb))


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
    return _evaluate("sphere_halfspace_distance", _sphere_halfspace, spec, (center, radius, normal, offset))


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
    return _evaluate("capsule_halfspace_distance", _capsule_halfspace, spec, (a, b, radius, normal, offset))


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
    return _evaluate("sphere_box_distance", _sphere_box, spec, (c, radius, center, rotation, half_extents))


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
    return _evaluate("capsule_box_distance", _capsule_box, spec, args)


# ---------------------------------------------------------------------------------------------
# Enclosing capsules of URDF collision primitives (numpy)

_DIMS = {"sphere": ("radius",), "cylinder": ("radius", "length"), "capsule": ("radius", "length")}


def _capsule_volume(radius: np.ndarray, half_length: np.ndarray) -> np.ndarray:
    return np.pi * radius**2 * 2 * half_length + 4 / 3 * np.pi * radius**3


def _tightest_capsule(rho: float, half: float) -> tuple[float, float]:
    r"""The smallest-volume capsule on the axis of a prism of radius ``rho``, half-length ``half``.

    The prism (a cylinder, or a box whose cross-section has half-diagonal ``rho``) is inside the
    capsule of half-length ℓ and radius R exactly when its rim reaches the end caps:
    ``R² ≥ rho² + u²`` with ``u = half − ℓ ∈ [0, half]``. The volume
    ``V(u) = 2π(rho² + u²)(half − u) + 4/3 π (rho² + u²)^{3/2}`` has ``V′(u) = 2π g(u)``,
    ``g(u) = 2 half u − 3u² − rho² + 2u sqrt(rho² + u²)``, and squaring ``g = 0`` gives the quartic
    ``5u⁴ − 12 half u³ + (2 rho² + 4 half²) u² − 4 rho² half u + rho⁴ = 0``; the minimum of V is at
    one of its real roots in [0, half] or at an end.

    Returns:
        ``(half_length, radius)`` of the capsule.
    """
    roots = np.roots([5.0, -12 * half, 2 * rho**2 + 4 * half**2, -4 * rho**2 * half, rho**4])
    real = roots.real[np.abs(roots.imag) <= 1e-9 * max(rho, half, 1e-300)]
    u = np.concatenate([[0.0, half], np.clip(real, 0.0, half)])
    radius = np.sqrt(rho**2 + u**2)
    best = int(np.argmin(_capsule_volume(radius, half - u)))
    return float(half - u[best]), float(radius[best])


def enclosing_capsule(
    kind: str, dims: Sequence[float], origin: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """The capsule enclosing a URDF collision primitive, in the link frame.

    - ``"sphere"``, dims ``(radius,)``: the zero-length capsule at its center.
    - ``"capsule"``, dims ``(radius, length)`` (length of the cylindrical part, along local z):
      itself, endpoints ``±length/2`` along z.
    - ``"cylinder"``, dims ``(radius, length)`` along local z: the smallest-volume capsule on the
      cylinder's axis that encloses it. That is not the capsule of the cylinder's radius with
      endpoints at ``±length/2``: a slightly larger radius lets the end caps come in (for radius
      0.05 and length 0.4, radius 0.0503 and endpoints at ±0.195), and a squat cylinder (length
      at most 2 radius/√3) is enclosed best by its circumscribed sphere (a zero-length capsule).
    - ``"box"``, dims ``(x, y, z)`` (side lengths): for each of the three box axes, the
      smallest-volume capsule on that axis through the center (radius at least the half-diagonal
      of the cross-section, end caps reaching the corners), and of the three the smallest: on
      the longest axis (the first of equal ones). A cube gets a short capsule, smaller than its
      circumscribed sphere.

    The fit for a cylinder or box is exact (a quartic's roots, see the source), it encloses the
    primitive, and it touches it at its rim or corners. It is the smallest among the capsules on
    the primitive's axes through its center, not necessarily the smallest capsule of any
    orientation.

    Args:
        kind: ``"sphere"``, ``"cylinder"``, ``"capsule"`` or ``"box"``.
        dims: The URDF dimensions, as listed above [length units], each >= 0.
        origin: The 4×4 homogeneous transform link-from-primitive (URDF ``<origin>``); ``None``
            for the identity.

    Returns:
        ``(p0, p1, radius)``: the core's endpoints in the link frame, shape (3,) each [length
        units], and the radius [length units].

    Raises:
        InvalidProblemError: An unknown kind, wrong or negative dims, or an origin that is not a
            rigid transform.
    """
    name = "enclosing_capsule"
    if kind not in (*_DIMS, "box"):
        raise InvalidProblemError(f"{name}: kind must be sphere, cylinder, capsule or box, got {kind!r}")
    labels = _DIMS.get(kind, ("x", "y", "z"))
    size = _numbers(name, "dims", dims).reshape(-1)
    if size.size != len(labels) or np.any(size < 0):
        raise InvalidProblemError(f"{name}: a {kind} needs dims {labels}, each >= 0, got {size.tolist()}")
    transform = np.eye(4) if origin is None else _numbers(name, "origin", origin)
    if transform.shape != (4, 4):
        raise InvalidProblemError(f"{name}: origin must be a 4x4 transform, got shape {transform.shape}")
    rot = transform[:3, :3]
    rigid = np.allclose(rot.T @ rot, np.eye(3), rtol=0, atol=_ROTATION_TOLERANCE)
    if not rigid or not np.allclose(transform[3], [0, 0, 0, 1], rtol=0, atol=0):
        raise InvalidProblemError(f"{name}: origin must be a rigid transform, got {transform.tolist()}")
    axis = 2
    if kind == "sphere":
        half, radius = 0.0, float(size[0])
    elif kind == "capsule":
        half, radius = float(size[1]) / 2, float(size[0])
    elif kind == "cylinder":
        half, radius = _tightest_capsule(float(size[0]), float(size[1]) / 2)
    else:
        h = size / 2
        fits = [_tightest_capsule(float(np.hypot(*np.delete(h, k))), float(h[k])) for k in range(3)]
        axis = int(np.argmin([_capsule_volume(r, ell) for ell, r in fits]))
        half, radius = fits[axis]
    direction = np.zeros(3)
    direction[axis] = half
    p0 = rot @ -direction + transform[:3, 3]
    p1 = rot @ direction + transform[:3, 3]
    return p0, p1, radius
