"""The exact distances between the work cell's primitives, on SX column vectors (also MX).

The elementary pieces, the candidates and the guards that :mod:`redres.model.world.geometry` documents;
the checked public functions are in :mod:`redres.model.world.geometry.distances`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import reduce
from itertools import combinations, product
from typing import Any, TypeVar

import casadi as ca

__all__ = [
    "EPS",
    "PARALLEL",
    "ROTATION_TOLERANCE",
    "Distance",
    "Symbolic",
    "capsule_box",
    "capsule_capsule",
    "capsule_halfspace",
    "point_box",
    "point_halfspace",
    "point_segment",
    "segment_box",
    "segment_halfspace",
    "segment_segment",
    "segment_sphere",
    "sphere_box",
    "sphere_capsule",
    "sphere_halfspace",
    "sphere_sphere",
]

EPS = 1e-12
"""Length guard [length units]: norms are ``sqrt(x + EPS²) − EPS``, shorter segments are points."""

PARALLEL = 1e-20
"""Squared sine of the angle below which two directions are treated as parallel."""

Symbolic = TypeVar("Symbolic", ca.SX, ca.MX)
Distance = Any
"""What the distance functions return: ``float`` for numeric inputs, else a 1×1 SX or MX."""

ROTATION_TOLERANCE = 1e-9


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


def point_segment(p, a, b):
    d = b - a
    gap = p - a - _projection(p, a, d) * d
    return _root(ca.dot(gap, gap))


def segment_segment(a0, a1, b0, b1):
    return _root(_segment_segment_sq(a0, a1 - a0, b0, b1 - b0))


def point_halfspace(p, normal, offset):
    return (ca.dot(normal, p) - offset) / ca.sqrt(ca.dot(normal, normal))


def segment_halfspace(a, b, normal, offset):
    return (ca.fmin(ca.dot(normal, a), ca.dot(normal, b)) - offset) / ca.sqrt(ca.dot(normal, normal))


def point_box(p, center, rotation, half_extents):
    return _box_signed(_box_frame(p, center, rotation), half_extents)


def _outside_parameter(code: Sequence, da: list, dh: list, dd: list, threshold: Symbolic, clamp: Callable):
    """The stationary parameter of the outside piece with sides ``code``, clamped to [0, 1].

    ``code[i]`` is σ_i = ±1 on the axes where the point is beyond a face and 0 elsewhere; the
    piece's squared distance ``Σ_code (a_i + s d_i − σ_i h_i)²`` is stationary at
    ``s = Σ (σ_i d_i h_i − d_i a_i) / Σ d_i²`` over those axes (0 where that sum vanishes).
    """
    num: Any = sum(c * dh_i - c * c * da_i for c, da_i, dh_i in zip(code, da, dh, strict=True))
    den: Any = sum(c * c * dd_i for c, dd_i in zip(code, dd, strict=True))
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
    slope: Any = -sum(alpha[k] * d[k] for k in range(n))
    num: Any = sum((ej[k] - ei[k]) * h[k] + alpha[k] * a[k] for k in range(n)) * slope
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
    threshold = PARALLEL * sum(dd[1:], dd[0])

    codes = [code for code in product((-1, 0, 1), repeat=n) if any(code)]
    values = []
    for code in codes:
        p = a + _outside_parameter(code, da, dh, dd, threshold, _clamp01) * d
        away = [ca.fmax(h[i] - c * p[i] if c else ca.fabs(p[i]) - h[i], 0) for i, c in enumerate(code)]
        values.append(_box_signed(p, h) + sum(away))
    best_out, code = _select(values, codes)
    p = a + _outside_parameter(code, da, dh, dd, threshold, _clamp01_strict) * d
    square: Any = sum(c * c * (p[i] - c * h[i]) ** 2 for i, c in enumerate(code))
    outside = _root(square)

    pieces = [(i, sign) for i in range(n) for sign in (1, -1)]
    pairs = [(i, si, j, sj) for (i, si), (j, sj) in combinations(pieces, 2)]
    values = []
    for pair in pairs:
        s, depth = _inside_line(pair, a, d, h, threshold, _clamp01)
        signed, m = _box_parts(a + s * d, h)
        values.append(signed + (depth + m) + (signed - m) + _same_sign(pair, d))
    best_in, pair = _select(values, pairs)
    inside = -_inside_line(pair, a, d, h, threshold, _clamp01_strict)[1]

    ends: list[Any] = [_box_signed(a, h), _box_signed(a + d, h)]
    return _select([best_in, *ends, best_out], [(inside,), *[(e,) for e in ends], (outside,)])[1][0]


def segment_box(a, b, center, rotation, half_extents):
    return _segment_box_box_frame(_box_frame(a, center, rotation), ca.mtimes(rotation.T, b - a), half_extents)


# Distances with radii


def sphere_sphere(c0, r0, c1, r1):
    w = c1 - c0
    return _root(ca.dot(w, w)) - r0 - r1


def segment_sphere(a, b, center, radius):
    return point_segment(center, a, b) - radius


def sphere_capsule(center, radius, a, b, capsule_radius):
    return point_segment(center, a, b) - radius - capsule_radius


def capsule_capsule(a0, a1, ra, b0, b1, rb):
    return segment_segment(a0, a1, b0, b1) - ra - rb


def sphere_halfspace(center, radius, normal, offset):
    return point_halfspace(center, normal, offset) - radius


def capsule_halfspace(a, b, radius, normal, offset):
    return segment_halfspace(a, b, normal, offset) - radius


def sphere_box(c, radius, center, rotation, half_extents):
    return point_box(c, center, rotation, half_extents) - radius


def capsule_box(a, b, radius, center, rotation, half_extents):
    return segment_box(a, b, center, rotation, half_extents) - radius
