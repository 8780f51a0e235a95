r"""A solid cylinder with flat caps: a column, a drum, the stub of a pipe.

**Its distance from a capsule** (core a–b, radius r). In the cylinder's frame (center c, unit
axis u, radius R, half-length h) a point p at axial coordinate z = u·(p − c) and distance ρ from
the axis has the signed distance

.. math:: \mathrm{sd}(p) = \lVert\max(q, 0)\rVert + \min(\max_i q_i, 0), \qquad q = (\rho - R,\ |z| - h),

exactly: outside, the distance in p's meridian plane to the rectangle [0, R] × [−h, h] (the side,
a cap, or the rim); inside, minus the depth to the nearest of the side and the caps. Along the
core, p(s) = a + s(b − a), sd is convex in s (the signed distance of a convex set is), so its
minimum over s ∈ [0, 1] is bracketed by :data:`GOLDEN_STEPS` steps of golden-section search
(values only compared) and refined by two Newton steps on d sd/ds = 0 (taken where they stay as
close, to :data:`NEWTON_SLACK`); the capsule's distance is that minimum minus r.

**Exact to rounding.** The value is sd at a point of the core, so never below the exact minimum,
and above it by at most |b − a|·0.618^48 ≈ 1e-10·|b − a| plus :data:`NEWTON_SLACK` (sd is
1-Lipschitz and the minimizer stays in the final bracket); where the closest point moves
smoothly (clear of the cylinder, or inside against one wall) the Newton steps make it exact to
rounding, and its derivatives, Hessian included, are those of the moving closest point. Like the
other distances (:mod:`redres.model.world.geometry`) it is finite with finite derivatives
everywhere: ρ is guarded at the axis (``sqrt(ρ² + EPS²) − EPS``), the distance has no guard
notch at the faces, and a Newton step is taken only where the curvature is clear of 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ... import _checks
from ...exceptions import InvalidProblemError
from .drawing import ARC_POINTS, Drawing, unit_normals
from .geometry import EPS
from .obstacle import Solid

__all__ = ["GOLDEN_STEPS", "NEWTON_SLACK", "CylinderObstacle", "segment_cylinder_distance"]

#: Golden-section steps that bracket the closest point of a capsule's core (to 0.618^48 of it).
GOLDEN_STEPS = 48
#: How much farther [length units] the Newton-refined point may be than the bracket's middle and
#: still be taken (their values differ by rounding where the minimum is smooth).
NEWTON_SLACK = 1e-12
_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0
_FUNCTIONS: dict[str, ca.Function] = {}


def _profile() -> ca.Function:
    """``(s, A, B, C, z0, dz, R, h) -> (sd, d sd/ds, d² sd/ds²)`` of the point p(s) of a segment, with
    |p(s)'s offset from the axis|² = A + 2Bs + Cs² and its axial coordinate z0 + s·dz."""
    if "profile" not in _FUNCTIONS:
        s, A, B, C, z0, dz, R, h = (ca.SX.sym(k) for k in ("s", "A", "B", "C", "z0", "dz", "R", "h"))
        rho = ca.sqrt(ca.fmax(A + 2 * B * s + C * s * s, 0) + EPS**2) - EPS
        q1, q2 = rho - R, ca.fabs(z0 + s * dz) - h
        m = ca.fmax(q1, q2)
        v1, v2, m_plus = ca.fmax(q1, 0), ca.fmax(q2, 0), ca.fmax(m, 0)
        vv = v1 * v1 + v2 * v2
        sd = m + (vv - m_plus * m_plus) / (ca.sqrt(vv + EPS**2) + m_plus)  # |v| outside, m inside
        d1 = ca.gradient(sd, s)
        _FUNCTIONS["profile"] = ca.Function(
            "cylinder_profile", [s, A, B, C, z0, dz, R, h], [sd, d1, ca.gradient(d1, s)]
        )
    return _FUNCTIONS["profile"]


def _segment_cylinder(a, b, c, u, R, h):
    """The signed distance of the segment a–b from the cylinder (center c, unit axis u, radius R,
    half-length h), on SX column vectors (see the module docstring)."""
    profile = _profile()
    d, w = b - a, a - c
    z0, dz = ca.dot(u, w), ca.dot(u, d)
    wp, dp = w - z0 * u, d - dz * u
    coef = (ca.dot(wp, wp), ca.dot(wp, dp), ca.dot(dp, dp), z0, dz, R, h)
    value = lambda s: profile(s, *coef)[0]
    lo, hi = ca.SX(0.0), ca.SX(1.0)
    x1, x2 = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
    f1, f2 = value(x1), value(x2)
    for _ in range(GOLDEN_STEPS):  # keeps a minimizer of the convex sd(p(s)) in [lo, hi]
        left = f1 <= f2
        lo, hi = ca.if_else(left, lo, x1), ca.if_else(left, x2, hi)
        x_new = ca.if_else(left, hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo))
        f_new = value(x_new)
        x1, x2 = ca.if_else(left, x_new, x2), ca.if_else(left, x1, x_new)
        f1, f2 = ca.if_else(left, f_new, f2), ca.if_else(left, f1, f_new)
    s0 = 0.5 * (lo + hi)
    s = s0
    for _ in range(2):  # Newton on d sd/ds = 0 where the curvature is clear of 0
        _, slope, curvature = profile(s, *coef)
        ok = curvature > 1e-9
        s = s - ca.if_else(ok, slope / (curvature + ca.logic_not(ok)), 0)
        s = ca.if_else(s <= 0, 0, ca.if_else(s >= 1, 1, s))
    # the refined point where it is as close (to rounding: at a smooth minimum the bracket's last
    # comparisons are rounding), the bracket's middle where Newton left it (at a kink)
    f0, f = value(s0), value(s)
    return ca.if_else(f <= f0 + NEWTON_SLACK, f, f0)


def segment_cylinder_distance(a, b, center, axis, radius, half_length):
    """The signed distance [length units] of the segment a–b from a solid cylinder with flat caps.

    Args:
        a, b: The segment's ends, shape (3,) each [length units] (numbers, or CasADi SX or MX).
        center: The cylinder's center, shape (3,) [length units].
        axis: Its axis, a unit vector, shape (3,).
        radius: Its radius >= 0 [length units].
        half_length: Half its length between the caps, >= 0 [length units].

    Returns:
        Positive when clear (the distance), negative inside (minus the deepest point's depth): a
        1×1 SX or MX for symbolic ends, else a float.
    """
    if "segment" not in _FUNCTIONS:
        syms = [ca.SX.sym(k, 3) for k in ("a", "b", "center", "axis")] + [ca.SX.sym("R"), ca.SX.sym("h")]
        _FUNCTIONS["segment"] = ca.Function(
            "segment_cylinder_distance",
            syms,
            [_segment_cylinder(*syms)],
            ["a", "b", "center", "axis", "radius", "half_length"],
            ["d"],
        )
    args = [
        v if isinstance(v, (ca.SX, ca.MX)) else ca.DM(np.asarray(v, float))
        for v in (a, b, center, axis, radius, half_length)
    ]
    if isinstance(a, ca.SX) or isinstance(b, ca.SX):  # written out, the obstacle's numbers folded in
        return _segment_cylinder(*[ca.SX(v) if isinstance(v, ca.DM) else ca.reshape(v, -1, 1) for v in args])
    out = _FUNCTIONS["segment"](*args)
    return out if isinstance(out, ca.MX) else float(np.asarray(out, float).reshape(-1)[0])


@dataclass(frozen=True, eq=False)
class CylinderObstacle(Solid):
    """A solid cylinder with flat caps that the robot's capsules (all, or ``links``) must stay out of.

    ``CylinderObstacle((0.5, 0.0, 0.4), (0, 0, 1), 0.05, 0.8)`` is an upright column of radius
    5 cm, 80 cm tall, centered 40 cm above the base.

    Args:
        center: Its center, halfway between the caps, shape (3,) [length units].
        axis: The direction of its axis, shape (3,), nonzero (kept as a unit vector).
        radius: Its radius > 0 [length units].
        length: Its length between the caps, >= 0 [length units].
        links: Names of the capsules it applies to; None: all of them.
        name: A label for reports (default ``"cylinder"``).
    """

    center: Sequence[float]
    axis: Sequence[float]
    radius: float
    length: float
    links: tuple[str, ...] | None = None
    name: str = "cylinder"

    def __post_init__(self):
        c = _checks.vector("cylinder center", self.center)
        if c.size != 3:
            raise InvalidProblemError(
                f"a cylinder is 3-D: center must have 3 coordinates, got {c.size} (in 2-D: a BoxObstacle)"
            )
        axis = _checks.direction("cylinder axis", self.axis, 3)[0]
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "radius", _checks.positive("cylinder radius", self.radius))
        object.__setattr__(self, "length", _checks.scalar("cylinder length", self.length, minimum=0))
        self._set_links(self.links)

    def distance(self, a, b, radius):
        """The signed distance of a capsule (core a–b, radius) from the cylinder (module docstring)."""
        return segment_cylinder_distance(a, b, self.center, self.axis, self.radius, self.length / 2) - radius

    def drawing(self, dim: int) -> Drawing:
        """Its two caps and its side (one quadrilateral per step round it), as faces."""
        c, u = np.asarray(self.center, float), np.asarray(self.axis, float)
        w1, w2 = unit_normals(u)
        phi = np.linspace(0.0, 2 * np.pi, ARC_POINTS, endpoint=False)[:, None]
        ring = self.radius * (np.cos(phi) * w1 + np.sin(phi) * w2)
        bottom, top = c - 0.5 * self.length * u + ring, c + 0.5 * self.length * u + ring
        nxt = np.roll(np.arange(ARC_POINTS), -1)
        side = [np.array([bottom[k], bottom[j], top[j], top[k]]) for k, j in enumerate(nxt)]
        return Drawing("cylinder", faces=(bottom, top, *side))
