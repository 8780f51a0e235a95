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
    A segment–box distance is about ten times a segment–segment one (its 43 candidates), a
    point's a few dozen instructions; the counts are in the README (*Measured choices*). A
    capsule or sphere adds one subtraction.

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

from typing import TYPE_CHECKING

from ...._lazy import lazy_attributes

if TYPE_CHECKING:
    from .capsules import enclosing_capsule
    from .distances import (
        capsule_box_distance,
        capsule_capsule_distance,
        capsule_halfspace_distance,
        point_box_distance,
        point_halfspace_distance,
        point_segment_distance,
        segment_box_distance,
        segment_halfspace_distance,
        segment_segment_distance,
        segment_sphere_distance,
        sphere_box_distance,
        sphere_capsule_distance,
        sphere_halfspace_distance,
        sphere_sphere_distance,
    )
    from .exact import EPS, PARALLEL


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


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["enclosing_capsule"], ".capsules"),
    **dict.fromkeys(
        [
            "capsule_box_distance",
            "capsule_capsule_distance",
            "capsule_halfspace_distance",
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
        ],
        ".distances",
    ),
    **dict.fromkeys(["EPS", "PARALLEL"], ".exact"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("capsules", "distances", "exact")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
