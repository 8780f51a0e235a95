"""redres.model.world.geometry against independent numpy references.

The references never use the module's formulas:

- *sampling + zoom*: the minimum over s in [0, 1] of a convex function of the point
  ``a + s (b − a)`` (its distance from a segment, its signed distance from a box, ...), sampled at
  401 points, then five times again on the two grid steps around the best sample. The last grid
  step is ``(1/400)·(1/200)⁵ ≈ 8e-15`` of the segment, and the functions sampled are 1-Lipschitz
  in the point, so the reference is exact to ``8e-15·|b − a|``: compared to 1e-9.
- *dense sampling of both sets* (a few named cases): 1001 points on each segment, or a grid on
  each face of a box. Compared to the sampling resolution, stated with each test.
- point–segment and point–box distances for the inner step of the zoom are written here with
  ``np.clip`` (a clamped projection, the nearest point of the box), not with the module's code.
"""

import casadi as ca
import numpy as np
import pytest

from redres.exceptions import InvalidProblemError
from redres.model.world import geometry as geo

TOL = 1e-9  # exact formulas against the sampling + zoom reference
K = 400  # random cases per dimension


# ------------------------------------------------------------------------------------------------
# Independent references (numpy, vectorized over the leading axes)


def np_point_segment(p, a, b):
    """Distance from points p (..., n) to segments a–b (broadcast), by a clamped projection."""
    d = b - a
    dd = np.sum(d * d, -1)
    s = np.clip(np.sum((p - a) * d, -1) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[..., None] * d), axis=-1)


def np_box_signed(p, h):
    """Signed distance of points p (..., n) in the box frame from the box |x_i| <= h_i."""
    outside = np.linalg.norm(p - np.clip(p, -h, h), axis=-1)
    depth = np.min(h - np.abs(p), axis=-1)
    return np.where(depth > 0, -depth, outside)


def min_along(f, a, b, m=401, zooms=5):
    """min over s in [0, 1] of the convex f(a + s (b − a)), for K segments a, b of shape (K, n)."""
    k = a.shape[0]
    lo, hi = np.zeros(k), np.ones(k)
    rows = np.arange(k)
    for _ in range(zooms + 1):
        s = lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, m)[None]
        values = f(a[:, None] + s[..., None] * (b - a)[:, None])
        j = np.argmin(values, 1)
        best, step, sj = values[rows, j], (hi - lo) / (m - 1), s[rows, j]
        lo, hi = np.maximum(sj - step, 0.0), np.minimum(sj + step, 1.0)
    return best


def ref_segment_segment(a0, a1, b0, b1):
    return min_along(lambda p: np_point_segment(p, b0[:, None], b1[:, None]), a0, a1)


def ref_segment_box(a, b, center, rot, h):
    """Reference signed distance; rot (K, n, n) world-from-box, h (K, n)."""
    a_box = np.einsum("kji,kj->ki", rot, a - center)
    b_box = np.einsum("kji,kj->ki", rot, b - center)
    return min_along(lambda p: np_box_signed(p, h[:, None]), a_box, b_box)


def brute_segments(a0, a1, b0, b1, m=1001):
    """Both segments sampled at m points; resolution (|a1 − a0| + |b1 − b0|)/(2(m − 1))."""
    s = np.linspace(0, 1, m)[:, None]
    pa, pb = a0 + s * (a1 - a0), b0 + s * (b1 - b0)
    return np.sqrt(np.min(np.sum((pa[:, None] - pb[None]) ** 2, -1)))


def box_surface(h, m=121):
    """Points on the surface of the box |x_i| <= h_i (3-D), an m×m grid on each face."""
    u = np.linspace(-1, 1, m)
    g1, g2 = np.meshgrid(u, u, indexing="ij")
    faces = []
    for axis in range(3):
        others = [i for i in range(3) if i != axis]
        for side in (-1, 1):
            f = np.zeros((m * m, 3))
            f[:, axis] = side * h[axis]
            f[:, others[0]] = g1.ravel() * h[others[0]]
            f[:, others[1]] = g2.ravel() * h[others[1]]
            faces.append(f)
    return np.concatenate(faces)


def random_rotations(rng, k, n):
    q, r = np.linalg.qr(rng.normal(size=(k, n, n)))
    q = q * np.sign(np.diagonal(r, axis1=1, axis2=2))[:, None, :]
    q[np.linalg.det(q) < 0, :, 0] *= -1
    return q


# ------------------------------------------------------------------------------------------------
# CasADi Functions of the module, built once


def _function(fun, *shapes):
    syms = [ca.SX.sym(f"x{i}", *shape) for i, shape in enumerate(shapes)]
    return ca.Function("f", syms, [fun(*syms)])


def _mapped(fun, *shapes):
    return _function(fun, *shapes).map(K)


def _evaluate_mapped(fmap, *args):
    """args: arrays (K, n) or (K,) or (K, n, n); mapped inputs are stacked horizontally."""
    cols = []
    for a in args:
        a = np.asarray(a, float)
        cols.append(np.hstack(list(a)) if a.ndim == 3 else (a.T if a.ndim == 2 else a[None, :]))
    return fmap(*cols).full().ravel()


def _gradient_function(fun, *shapes):
    """(value, gradient, Hessian) of fun with respect to all its arguments (flattened, column-major)."""
    syms = [ca.SX.sym(f"x{i}", *shape) for i, shape in enumerate(shapes)]
    x = ca.vertcat(*[ca.vec(s) for s in syms])
    e = fun(*syms)
    f = ca.Function("g", [x], [e, ca.gradient(e, x), ca.hessian(e, x)[0]])
    return lambda *args: [v.full() for v in f(_flat(args))]


def _flat(args):
    return np.concatenate([np.ravel(np.asarray(a, float), order="F") for a in args])


# ------------------------------------------------------------------------------------------------
# Point–segment and segment–segment


@pytest.mark.parametrize("n", [2, 3])
def test_point_segment_random(n):
    rng = np.random.default_rng(1)
    p, a, b = rng.uniform(-1, 1, (3, K, n))
    b[:20] = a[:20]  # zero-length segments
    p[20:40] = a[20:40] + rng.uniform(0, 1, (20, 1)) * (b[20:40] - a[20:40])  # on the segment
    got = _evaluate_mapped(_mapped(geo.point_segment_distance, (n, 1), (n, 1), (n, 1)), p, a, b)
    ref = min_along(lambda q: np.linalg.norm(q - p[:, None], axis=-1), a, b)
    np.testing.assert_allclose(got, ref, rtol=0, atol=TOL)


@pytest.mark.parametrize("n", [2, 3])
def test_segment_segment_random(n):
    """Random, parallel, anti-parallel, nearly parallel, zero-length and crossing segments."""
    rng = np.random.default_rng(2)
    a0, a1, b0, b1 = rng.uniform(-1, 1, (4, K, n))
    q = K // 8
    d = a1 - a0
    b1[:q] = b0[:q] + rng.uniform(-2, 2, (q, 1)) * d[:q]  # parallel and anti-parallel
    b0[q : 2 * q] = a0[q : 2 * q] + rng.uniform(-0.5, 0.5, (q, 1)) * d[q : 2 * q]  # collinear
    b1[q : 2 * q] = b0[q : 2 * q] + rng.uniform(-2, 2, (q, 1)) * d[q : 2 * q]
    b1[2 * q : 3 * q] = b0[2 * q : 3 * q] + d[2 * q : 3 * q] + 1e-7 * rng.normal(size=(q, n))  # near
    a1[3 * q : 3 * q + 10] = a0[3 * q : 3 * q + 10]  # a point
    b1[3 * q + 5 : 3 * q + 15] = b0[3 * q + 5 : 3 * q + 15]  # b a point (the first five: both)
    mid = rng.uniform(-1, 1, (q, n))  # crossing at an interior point of both
    a0[4 * q : 5 * q], a1[4 * q : 5 * q] = mid - d[4 * q : 5 * q] / 3, mid + 2 * d[4 * q : 5 * q] / 3
    e = b1[4 * q : 5 * q] - b0[4 * q : 5 * q]
    b0[4 * q : 5 * q], b1[4 * q : 5 * q] = mid - e / 2, mid + e / 2
    shape = (n, 1)
    got = _evaluate_mapped(_mapped(geo.segment_segment_distance, shape, shape, shape, shape), a0, a1, b0, b1)
    ref = ref_segment_segment(a0, a1, b0, b1)
    np.testing.assert_allclose(got, ref, rtol=0, atol=TOL)
    np.testing.assert_allclose(got[4 * q : 5 * q], 0, atol=TOL)
    swapped = _evaluate_mapped(
        _mapped(geo.segment_segment_distance, shape, shape, shape, shape), b1, b0, a1, a0
    )
    np.testing.assert_allclose(swapped, got, rtol=0, atol=TOL)


SEGMENT_CASES = {
    # name: (a0, a1, b0, b1, exact distance in 3-D, exact distance of the 2-D case without z)
    "parallel": ([0, 0, 0], [1, 0, 0], [0.2, 0.5, 0], [1.4, 0.5, 0], 0.5, 0.5),
    "anti-parallel overlapping": (
        [0, 0, 0],
        [1, 0, 0],
        [1.4, 0.5, 0.3],
        [0.2, 0.5, 0.3],
        np.hypot(0.5, 0.3),
        0.5,
    ),
    "parallel apart": ([0, 0, 0], [1, 0, 0], [1.3, 0.4, 0], [2, 0.4, 0], 0.5, 0.5),
    "collinear overlapping": ([0, 0, 0], [1, 0, 0], [1.5, 0, 0], [0.5, 0, 0], 0.0, 0.0),
    "collinear apart": ([0, 0, 0], [1, 0, 0], [2, 0, 0], [1.25, 0, 0], 0.25, 0.25),
    "crossing": ([0, 0, 0], [1, 0, 0], [0.5, -1, 0], [0.5, 1, 0], 0.0, 0.0),
    "skew": ([0, 0, 0], [1, 0, 0], [0.3, -1, 0.7], [0.3, 1, 0.7], 0.7, 0.0),
    "skew, ends closest": ([0, 0, 0], [1, 0, 0], [1.5, 0.2, 0.1], [1.5, 1, 0.1], np.sqrt(0.3), np.sqrt(0.29)),
    "T touching": ([0, 0, 0], [1, 0, 0], [0.4, 0, 0], [0.4, 1, 1], 0.0, 0.0),
    "point to segment": ([0.5, 0.5, 0.5], [0.5, 0.5, 0.5], [0, 0, 0], [1, 0, 0], np.sqrt(0.5), 0.5),
    "two points": ([0, 0, 0], [0, 0, 0], [0, 0.3, 0.4], [0, 0.3, 0.4], 0.5, 0.3),
    "coincident points": ([0.1, 0.2, 0.3], [0.1, 0.2, 0.3], [0.1, 0.2, 0.3], [0.1, 0.2, 0.3], 0.0, 0.0),
}


@pytest.mark.parametrize("name", SEGMENT_CASES)
@pytest.mark.parametrize("n", [2, 3])
def test_segment_segment_cases(name, n):
    """Exact values, and both segments sampled at 1001 points: resolution (|a| + |b|)/2000."""
    *points, exact3, exact2 = SEGMENT_CASES[name]
    a0, a1, b0, b1 = (np.array(p, float)[:n] for p in points)
    got = geo.segment_segment_distance(a0, a1, b0, b1)
    assert got == pytest.approx(exact3 if n == 3 else exact2, abs=TOL)
    brute = brute_segments(a0, a1, b0, b1)
    resolution = (np.linalg.norm(a1 - a0) + np.linalg.norm(b1 - b0)) / 2000
    assert brute - resolution - TOL <= got <= brute + TOL


def test_segment_segment_2d_crossing_and_touching():
    assert geo.segment_segment_distance([0, 0], [1, 1], [0, 1], [1, 0]) == pytest.approx(0, abs=TOL)
    assert geo.segment_segment_distance([0, 0], [1, 0], [0.5, 0], [0.5, 1]) == pytest.approx(0, abs=TOL)
    assert geo.segment_segment_distance([0, 0], [1, 0], [2, 1], [3, 5]) == pytest.approx(np.sqrt(2), abs=TOL)


def test_segment_segment_is_continuous_through_parallel():
    """Rotating one segment through parallel (angles down to 1e-13 rad): no jump in the value."""
    f = _function(geo.segment_segment_distance, (3, 1), (3, 1), (3, 1), (3, 1)).map(1201)
    angles = np.concatenate([-np.logspace(-2, -13, 600), [0.0], np.logspace(-13, -2, 600)])
    k = angles.size
    a0, a1 = np.tile([-1.0, 0, 0], (k, 1)), np.tile([1.0, 0, 0], (k, 1))
    direction = np.stack([np.cos(angles), np.sin(angles), np.zeros(k)], 1)
    b0 = np.array([0.2, 0.0, 0.3]) - 0.7 * direction
    b1 = np.array([0.2, 0.0, 0.3]) + 0.9 * direction
    got = _evaluate_mapped(f, a0, a1, b0, b1)
    np.testing.assert_allclose(got, 0.3, rtol=0, atol=TOL)  # the lines cross over both segments
    b0[:, 2] += np.linspace(0, 0.4, k)  # and tilted out of plane on the way
    got = _evaluate_mapped(f, a0, a1, b0, b1)
    np.testing.assert_allclose(got, ref_segment_segment(a0, a1, b0, b1), rtol=0, atol=TOL)


# ------------------------------------------------------------------------------------------------
# Distances with radii


def test_capsules_and_spheres():
    rng = np.random.default_rng(3)
    a0, a1, b0, b1, c = rng.uniform(-1, 1, (5, 50, 3))
    ra, rb, rc = rng.uniform(0, 0.5, (3, 50))
    ref_seg = ref_segment_segment(a0, a1, b0, b1)
    ref_pt = min_along(lambda q: np.linalg.norm(q - c[:, None], axis=-1), a0, a1)
    for i in range(50):
        got = geo.capsule_capsule_distance(a0[i], a1[i], ra[i], b0[i], b1[i], rb[i])
        assert got == pytest.approx(ref_seg[i] - ra[i] - rb[i], abs=TOL)
        got = geo.sphere_capsule_distance(c[i], rc[i], a0[i], a1[i], ra[i])
        assert got == pytest.approx(ref_pt[i] - rc[i] - ra[i], abs=TOL)
        assert geo.segment_sphere_distance(a0[i], a1[i], c[i], rc[i]) == pytest.approx(
            ref_pt[i] - rc[i], abs=TOL
        )
        exact = np.linalg.norm(c[i] - b0[i]) - rc[i] - rb[i]
        assert geo.sphere_sphere_distance(c[i], rc[i], b0[i], rb[i]) == pytest.approx(exact, abs=TOL)
    # touching and overlapping capsules
    assert geo.capsule_capsule_distance(
        [0, 0, 0], [1, 0, 0], 0.2, [0, 0.5, 0], [1, 0.5, 0], 0.3
    ) == pytest.approx(0, abs=TOL)
    assert geo.capsule_capsule_distance(
        [0, 0, 0], [1, 0, 0], 0.2, [0.5, -1, 0], [0.5, 1, 0], 0.1
    ) == pytest.approx(-0.3, abs=TOL)


# ------------------------------------------------------------------------------------------------
# Half-spaces


def test_segment_halfspace():
    normal, offset = np.array([0.0, 0.0, 2.0]), 0.2  # the table z <= 0.1, normal not unit
    # a capsule lying on the table edge-on: core parallel to the plane at height = radius
    assert geo.capsule_halfspace_distance(
        [0, 0, 0.35], [1, 0.3, 0.35], 0.25, normal, offset
    ) == pytest.approx(0, abs=TOL)
    assert geo.capsule_halfspace_distance([0, 0, 0.35], [1, 0, 0.35], 0.2, normal, offset) == pytest.approx(
        0.05, abs=TOL
    )
    assert geo.capsule_halfspace_distance([0, 0, 0.05], [1, 0, 0.3], 0.1, normal, offset) == pytest.approx(
        -0.15, abs=TOL
    )
    assert geo.sphere_halfspace_distance([3, 1, 0.4], 0.1, normal, offset) == pytest.approx(0.2, abs=TOL)
    assert geo.point_halfspace_distance([3, 1, -0.4], normal, offset) == pytest.approx(-0.5, abs=TOL)
    rng = np.random.default_rng(4)
    for n in (2, 3):
        a, b, nrm = rng.uniform(-1, 1, (3, 100, n))
        off = rng.uniform(-1, 1, 100)
        s = np.linspace(0, 1, 2001)[None, :, None]
        pts = a[:, None] + s * (b - a)[:, None]
        ref = np.min(np.sum(pts * nrm[:, None], -1) - off[:, None], 1) / np.linalg.norm(nrm, axis=1)
        for i in range(100):
            assert geo.segment_halfspace_distance(a[i], b[i], nrm[i], off[i]) == pytest.approx(
                ref[i], abs=TOL
            )


# ------------------------------------------------------------------------------------------------
# Boxes


BOX_H = np.array([0.3, 0.2, 0.1])
BOX_C = np.array([0.1, -0.2, 0.3])
BOX_R = random_rotations(np.random.default_rng(5), 1, 3)[0]


def _world(p):
    return BOX_C + BOX_R @ np.asarray(p, float)


BOX_CASES = {
    # name: segment in the box frame of the box |x| <= (0.3, 0.2, 0.1), exact signed distance
    "face, parallel": ([0.5, -0.1, -0.05], [0.5, 0.15, 0.08], 0.2),
    "face, oblique": ([0.4, 0.0, 0.0], [0.7, 0.1, 0.0], 0.1),
    "face, crossing over": ([0.5, -0.5, 0.0], [0.5, 0.5, 0.0], 0.2),
    "edge, parallel": ([0.4, 0.3, -0.5], [0.4, 0.3, 0.5], np.hypot(0.1, 0.1)),
    "edge, oblique": ([0.6, 0.2, 0.1], [0.3, 0.5, 0.1], 0.3 / np.sqrt(2)),
    "corner": ([0.4, 0.3, 0.2], [0.9, 0.3, 0.2], np.sqrt(0.03)),
    "corner, oblique": ([0.5, 0.4, 0.3], [0.1, 0.4, 0.3], np.sqrt(0.08)),
    "touching a face": ([0.3, -0.1, 0.0], [0.8, 0.1, 0.0], 0.0),
    "lying on a face": ([-0.2, 0.2, -0.05], [0.2, 0.2, 0.05], 0.0),
    "touching an edge": ([0.3, 0.2, -1.0], [0.3, 0.2, 1.0], 0.0),
    "through the center along x": ([-1, 0, 0], [1, 0, 0], -0.1),
    "through the center along z": ([0, 0, -1], [0, 0, 1], -0.1),
    "through the center, diagonal": ([-0.3, -0.3, -0.3], [0.3, 0.3, 0.3], -0.1),
    "entering a face": ([0.25, 0.0, 0.0], [0.6, 0.0, 0.0], -0.05),
    "inside": ([-0.2, 0.1, 0.02], [0.1, -0.1, 0.0], -0.1),
    "a point inside": ([0.25, 0.1, 0.0], [0.25, 0.1, 0.0], -0.05),
    "a point at the corner": ([0.3, 0.2, 0.1], [0.3, 0.2, 0.1], 0.0),
}


@pytest.mark.parametrize("name", BOX_CASES)
def test_segment_box_cases(name):
    """Exact values, the zoom reference, and (clear cases) the box surface sampled on a 121×121
    grid per face: resolution half the largest cell diagonal."""
    a_box, b_box, exact = BOX_CASES[name]
    a_box, b_box = np.array(a_box, float), np.array(b_box, float)
    a, b = _world(a_box), _world(b_box)
    got = geo.segment_box_distance(a, b, BOX_C, BOX_R, BOX_H)
    assert got == pytest.approx(exact, abs=TOL)
    ref = ref_segment_box(a[None], b[None], BOX_C[None], BOX_R[None], BOX_H[None])[0]
    assert got == pytest.approx(ref, abs=TOL)
    if exact > 0:
        brute = np.min(np_point_segment(box_surface(BOX_H), a_box, b_box))
        resolution = np.sqrt(np.sum(np.sort(2 * BOX_H / 120)[1:] ** 2)) / 2
        assert brute - resolution - TOL <= got <= brute + TOL


@pytest.mark.parametrize("n", [2, 3])
def test_segment_box_random(n):
    """Random boxes and segments: clear, touching, crossing and inside; also axis-aligned and
    diagonal directions (exact zeros and ties in the box frame)."""
    rng = np.random.default_rng(6 + n)
    a, b = rng.uniform(-1.2, 1.2, (2, K, n))
    center = rng.uniform(-0.2, 0.2, (K, n))
    h = rng.uniform(0.05, 0.8, (K, n))
    rot = random_rotations(rng, K, n)
    q = K // 8
    rot[: 4 * q] = np.eye(n)
    b[:q] = a[:q]
    b[:q, 0] += rng.uniform(-1, 1, q)  # along an axis
    b[q : 2 * q] = a[q : 2 * q] + rng.uniform(-1, 1, (q, 1))  # along a diagonal
    h[2 * q : 3 * q] = h[2 * q : 3 * q, :1]  # a cube, and a diagonal through its center
    center[2 * q : 3 * q] = 0
    a[2 * q : 3 * q] = -rng.uniform(0, 1, (q, 1))
    b[2 * q : 3 * q] = rng.uniform(0, 1, (q, 1))
    b[3 * q : 4 * q] = a[3 * q : 4 * q]  # points
    face = 5 * q  # segments on a face plane
    a[4 * q : face, 0] = b[4 * q : face, 0] = center[4 * q : face, 0] + h[4 * q : face, 0]
    shape, mat = (n, 1), (n, n)
    f = _mapped(geo.segment_box_distance, shape, shape, shape, mat, shape)
    got = _evaluate_mapped(f, a, b, center, rot, h)
    ref = ref_segment_box(a, b, center, rot, h)
    np.testing.assert_allclose(got, ref, rtol=0, atol=TOL)
    assert np.mean(ref < 0) > 0.2 and np.mean(ref > 0) > 0.2  # both regimes are covered
    # the capsule and sphere versions subtract their radius
    radius = rng.uniform(0, 0.3, K)
    f = _mapped(geo.capsule_box_distance, shape, shape, (1, 1), shape, mat, shape)
    np.testing.assert_allclose(_evaluate_mapped(f, a, b, radius, center, rot, h), ref - radius, atol=TOL)
    f = _mapped(geo.sphere_box_distance, shape, (1, 1), shape, mat, shape)
    ref_points = np_box_signed(np.einsum("kji,kj->ki", rot, a - center), h)
    np.testing.assert_allclose(_evaluate_mapped(f, a, radius, center, rot, h), ref_points - radius, atol=TOL)
    f = _mapped(geo.point_box_distance, shape, shape, mat, shape)
    np.testing.assert_allclose(_evaluate_mapped(f, a, center, rot, h), ref_points, atol=TOL)


def test_point_box_on_the_surface_and_inside():
    h = np.array([0.3, 0.2, 0.1])
    for p, exact in [
        ([0.3, 0.0, 0.0], 0.0),
        ([0.3, 0.2, 0.0], 0.0),
        ([0.3, 0.2, 0.1], 0.0),
        ([0.0, 0.0, 0.0], -0.1),
        ([0.25, 0.0, 0.0], -0.05),
        ([0.5, 0.5, 0.5], np.sqrt(0.04 + 0.09 + 0.16)),
        ([0.0, 0.0, -0.4], 0.3),
    ]:
        assert geo.point_box_distance(p, [0, 0, 0], None, h) == pytest.approx(exact, abs=TOL)


# ------------------------------------------------------------------------------------------------
# Derivatives


def _degenerate_cases():
    """(function, shapes, argument lists) at the configurations where guards act."""
    v3, s1, m3 = (3, 1), (1, 1), (3, 3)
    box = ([0.0, 0.0, 0.0], np.eye(3), [0.3, 0.2, 0.1])
    rot = random_rotations(np.random.default_rng(8), 1, 3)[0]
    seg = [
        ([0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]),  # parallel
        ([0, 0, 0], [1, 0, 0], [1.5, 0, 0], [0.5, 0, 0]),  # collinear overlapping
        ([0, 0, 0], [1, 0, 0], [0.5, -1, 0], [0.5, 1, 0]),  # crossing
        ([0, 0, 0], [1, 0, 0], [0.4, 0, 0], [0.4, 1, 1]),  # touching
        ([0.5, 0.5, 0], [0.5, 0.5, 0], [0, 0, 0], [1, 0, 0]),  # zero-length
        ([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]),  # all coincident
        ([0, 0, 0], [0, 0, 0], [1, 0, 0], [1, 0, 0]),  # two points
    ]
    segment_box = [
        ([-1, 0, 0], [1, 0, 0]),  # through the center, along an axis
        ([-0.3, -0.3, -0.3], [0.3, 0.3, 0.3]),  # through the center, diagonal
        ([-0.1, 0.2, 0.0], [0.1, 0.2, 0.0]),  # on a face
        ([-0.5, 0.2, 0.1], [0.5, 0.2, 0.1]),  # on an edge
        ([0.3, 0.2, 0.1], [0.3, 0.2, 0.1]),  # a point at a corner
        ([0.3, 0.2, 0.1], [0.6, 0.5, 0.4]),  # from a corner, diagonal
        ([0, 0, 0], [0, 0, 0]),  # a point at the center
        ([0.5, 0.5, 0.5], [0.5, 0.5, 0.5]),  # a point outside a corner
        ([0.4, 0.4, -1], [0.4, 0.4, 1]),  # parallel to an edge
    ]
    return [
        (geo.segment_segment_distance, (v3,) * 4, seg),
        (
            geo.capsule_capsule_distance,
            (v3, v3, s1, v3, v3, s1),
            [(a, b, 0.1, c, d, 0.2) for a, b, c, d in seg],
        ),
        (geo.point_segment_distance, (v3,) * 3, [([0.5, 0, 0], [0, 0, 0], [1, 0, 0]), ([0, 0, 0],) * 3]),
        (geo.segment_halfspace_distance, (v3, v3, v3, s1), [([0, 0, 1], [1, 0, 1], [0, 0, 1], 1.0)]),
        (geo.point_box_distance, (v3, v3, m3, v3), [(a, *box) for a, _ in segment_box]),
        (geo.segment_box_distance, (v3, v3, v3, m3, v3), [(a, b, *box) for a, b in segment_box]),
        (
            geo.segment_box_distance,
            (v3, v3, v3, m3, v3),
            [
                (rot @ np.array(a, float), rot @ np.array(b, float), [0, 0, 0], rot, box[2])
                for a, b in segment_box
            ],
        ),
    ]


def test_derivatives_are_finite_at_degenerate_configurations():
    for fun, shapes, cases in _degenerate_cases():
        g = _gradient_function(fun, *shapes)
        for args in cases:
            value, grad, hess = g(*[np.asarray(x, float) for x in args])
            assert np.all(np.isfinite(value)) and np.all(np.isfinite(grad)) and np.all(np.isfinite(hess)), (
                fun.__name__,
                args,
            )


def test_gradients_match_finite_differences_at_generic_points():
    rng = np.random.default_rng(9)
    v3, m3 = (3, 1), (3, 3)
    rot = random_rotations(rng, 1, 3)[0]
    h = np.array([0.3, 0.2, 0.1])
    checks = [
        (geo.segment_segment_distance, (v3,) * 4, lambda: list(rng.uniform(-1, 1, (4, 3)))),
        (geo.point_segment_distance, (v3,) * 3, lambda: list(rng.uniform(-1, 1, (3, 3)))),
        (
            lambda a, b: geo.segment_box_distance(a, b, [0.1, 0, 0], rot, h),
            (v3, v3),
            lambda: list(rng.uniform(-0.7, 0.7, (2, 3))),
        ),
        (geo.segment_box_distance, (v3, v3, v3, m3, v3), None),
        (
            lambda p: geo.point_box_distance(p, [0.1, 0, 0], rot, h),
            (v3,),
            lambda: [rng.uniform(-0.5, 0.5, 3)],
        ),
    ]
    for fun, shapes, draw in checks:
        if draw is None:  # the box's own data too (rotation perturbed as a matrix)
            draw = lambda: [*rng.uniform(-0.7, 0.7, (2, 3)), rng.uniform(-0.1, 0.1, 3), rot, h]
        x = ca.SX.sym("x", sum(int(np.prod(s)) for s in shapes))
        parts = ca.vertsplit(x, list(np.cumsum([0] + [int(np.prod(s)) for s in shapes])))
        e = fun(*[ca.reshape(p, *shape) for p, shape in zip(parts, shapes, strict=True)])
        f = ca.Function("f", [x], [e, ca.gradient(e, x)])
        for _ in range(30):
            x0 = _flat(draw())
            step, eye = 1e-6, np.eye(x0.size)
            fd = [(float(f(x0 + step * u)[0]) - float(f(x0 - step * u)[0])) / (2 * step) for u in eye]
            np.testing.assert_allclose(f(x0)[1].full().ravel(), fd, rtol=0, atol=1e-6, err_msg=str(x0))


def test_gradients_are_bounded_by_one_per_point():
    """The distances are 1-Lipschitz in each point: no guard inflates a gradient, also at ties."""
    for fun, shapes, cases in _degenerate_cases():
        if fun in (geo.segment_halfspace_distance,):
            continue
        g = _gradient_function(fun, *shapes)
        for args in cases:
            grad = g(*[np.asarray(x, float) for x in args])[1].ravel()
            points = [i for i, s in enumerate(shapes) if s == (3, 1)][:2]
            offsets = np.cumsum([0] + [int(np.prod(s)) for s in shapes])
            for i in points:
                assert np.linalg.norm(grad[offsets[i] : offsets[i] + 3]) <= 1 + 1e-6, (fun.__name__, args)


@pytest.mark.parametrize("n", [2, 3])
def test_gradients_on_a_grid_are_bounded_and_finite(n):
    """Coordinates on a 1/4 grid: ends on faces, edges and corners, parallel, collinear and
    diagonal segments, points — ties everywhere. Each end's gradient has norm <= 1 and every
    Hessian entry is finite, and moderate (no 1/EPS) except at a guarded cone: crossing segments."""
    rng = np.random.default_rng(11 + n)
    snap = lambda x: np.round(x * 4) / 4
    a, b, c0, c1 = snap(rng.uniform(-1.2, 1.2, (4, K, n)))
    h = snap(rng.uniform(0.1, 0.8, (K, n))) + 0.25
    shape = (n, 1)
    for fun, args, shapes in [
        (
            geo.segment_box_distance,
            (a, b, np.zeros((K, n)), np.tile(np.eye(n), (K, 1, 1)), h),
            (shape,) * 3 + ((n, n), shape),
        ),
        (geo.segment_segment_distance, (a, b, c0, c1), (shape,) * 4),
    ]:
        syms = [ca.SX.sym(f"x{i}", *sh) for i, sh in enumerate(shapes)]
        ends = ca.vertcat(*syms[:2]) if fun is geo.segment_box_distance else ca.vertcat(*syms)
        e = fun(*syms)
        f = ca.Function("f", syms, [e, ca.gradient(e, ends), ca.triu(ca.hessian(e, ends)[0])]).map(K)
        cols = [np.hstack(list(x)) if x.ndim == 3 else x.T for x in args]
        value, grad, hess = (v.full() for v in f(*cols))
        norms = np.linalg.norm(grad.reshape(-1, n, K), axis=1)
        assert np.max(norms) <= 1 + 1e-9, fun.__name__
        assert np.all(np.isfinite(hess)), fun.__name__
        largest = np.max(np.abs(hess).reshape(hess.shape[0], K, -1), axis=(0, 2))  # per case
        cone = (value.ravel() == 0) & (fun is geo.segment_segment_distance)
        assert np.max(largest[~cone]) < 1e3, fun.__name__


# ------------------------------------------------------------------------------------------------
# Inputs and outputs


def test_types_and_shapes():
    a, b = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]
    value = geo.segment_segment_distance(a, b, [0, 1, 0], [1, 1, 0])
    assert isinstance(value, float) and value == pytest.approx(1.0, abs=TOL)
    assert geo.segment_segment_distance(ca.DM(a), np.array(b), np.array([[0, 1, 0]]), [1, 1, 0]) == value
    x = ca.SX.sym("x", 1, 3)  # a row vector
    e = geo.segment_segment_distance(x, b, [0, 1, 0], [1, 1, 0])
    assert isinstance(e, ca.SX) and e.shape == (1, 1)
    assert float(ca.Function("f", [x], [e])(ca.DM(a).T)) == value
    m = ca.MX.sym("m", 3)
    e = geo.segment_box_distance(m, b, [0, 0, 0.5], None, [0.1, 0.1, 0.1])
    assert isinstance(e, ca.MX)
    assert float(ca.Function("f", [m], [e])(a)) == pytest.approx(0.4, abs=TOL)
    r = ca.SX.sym("r")
    e = geo.capsule_box_distance(a, b, r, [0, 0, 0.5], None, [0.1, 0.1, 0.1])
    assert float(ca.Function("f", [r], [e])(0.1)) == pytest.approx(0.3, abs=TOL)


@pytest.mark.parametrize(
    "call",
    [
        lambda: geo.segment_segment_distance([0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [1, 1, 0, 0]),
        lambda: geo.segment_segment_distance([0, 0, 0], [1, 0], [0, 1, 0], [1, 1, 0]),
        lambda: geo.segment_segment_distance([0, 0, np.nan], [1, 0, 0], [0, 1, 0], [1, 1, 0]),
        lambda: geo.segment_segment_distance([0, 0, "x"], [1, 0, 0], [0, 1, 0], [1, 1, 0]),
        lambda: geo.capsule_capsule_distance([0, 0, 0], [1, 0, 0], -0.1, [0, 1, 0], [1, 1, 0], 0.1),
        lambda: geo.segment_halfspace_distance([0, 0, 0], [1, 0, 0], [0, 0, 0], 0.0),
        lambda: geo.segment_box_distance([0, 0, 0], [1, 0, 0], [0, 0, 0], np.ones((3, 3)), [1, 1, 1]),
        lambda: geo.segment_box_distance([0, 0, 0], [1, 0, 0], [0, 0, 0], np.eye(2), [1, 1, 1]),
        lambda: geo.segment_box_distance([0, 0, 0], [1, 0, 0], [0, 0, 0], None, [1, -1, 1]),
        lambda: geo.segment_box_distance(ca.SX.sym("a", 2), [1, 0, 0], [0, 0, 0], None, [1, 1, 1]),
        lambda: geo.sphere_sphere_distance([0, 0, 0], [1, 2], [1, 0, 0], 0.1),
    ],
)
def test_bad_inputs_raise(call):
    with pytest.raises(InvalidProblemError):
        call()


def test_instruction_counts_stay_small():
    """The sizes reported in the module's documentation (a regression guard, loose)."""
    v3 = (3, 1)
    f = _function(lambda a, b: geo.segment_box_distance(a, b, [0.1, 0, 0], None, [0.3, 0.2, 0.1]), v3, v3)
    assert f.n_instructions() < 3000
    assert _function(geo.segment_segment_distance, v3, v3, v3, v3).n_instructions() < 400


# ------------------------------------------------------------------------------------------------
# Enclosing capsules


def _capsule_contains(p0, p1, radius, points):
    return np.max(np_point_segment(points, p0, p1)) <= radius + 1e-12


def _capsule_volume(p0, p1, radius):
    return np.pi * radius**2 * np.linalg.norm(p1 - p0) + 4 / 3 * np.pi * radius**3


def _cylinder_rim(r, length, m=720):
    t = np.linspace(0, 2 * np.pi, m)
    rim = np.stack([r * np.cos(t), r * np.sin(t), np.zeros(m)], 1)
    return np.concatenate([rim + np.array([0, 0, length / 2]), rim - np.array([0, 0, length / 2])])


def _box_corners(size):
    return np.array(np.meshgrid(*[[-s / 2, s / 2] for s in size], indexing="ij")).reshape(3, -1).T


def test_enclosing_capsule_sphere_capsule_and_origin():
    origin = np.eye(4)
    origin[:3, :3] = random_rotations(np.random.default_rng(11), 1, 3)[0]
    origin[:3, 3] = [0.1, 0.2, 0.3]
    p0, p1, r = geo.enclosing_capsule("sphere", [0.2], origin)
    np.testing.assert_allclose([p0, p1], [origin[:3, 3]] * 2)
    assert r == 0.2
    p0, p1, r = geo.enclosing_capsule("capsule", [0.05, 0.4])
    np.testing.assert_allclose([p0, p1], [[0, 0, -0.2], [0, 0, 0.2]])
    assert r == 0.05
    q0, q1, rr = geo.enclosing_capsule("cylinder", [0.05, 0.4], origin)
    c0, c1, cr = geo.enclosing_capsule("cylinder", [0.05, 0.4])
    np.testing.assert_allclose([q0, q1], [origin[:3, :3] @ c + origin[:3, 3] for c in (c0, c1)], atol=1e-15)
    assert rr == cr


@pytest.mark.parametrize("dims", [(0.05, 0.4), (0.1, 0.1), (0.5, 0.05), (0.05, 0.0)])
def test_enclosing_capsule_cylinder(dims):
    r, length = dims
    p0, p1, radius = geo.enclosing_capsule("cylinder", dims)
    rim = _cylinder_rim(r, length)
    assert _capsule_contains(p0, p1, radius, rim)
    assert np.max(np_point_segment(rim, p0, p1)) == pytest.approx(radius, abs=1e-9)  # touches the rim
    naive = _capsule_volume(np.array([0, 0, -length / 2]), np.array([0, 0, length / 2]), r)
    assert _capsule_volume(p0, p1, radius) <= naive + 1e-15
    # no capsule on the axis is smaller: brute force over the end-cap position
    u = np.linspace(0, length / 2, 20001)
    brute = np.min(2 * np.pi * (r**2 + u**2) * (length / 2 - u) + 4 / 3 * np.pi * (r**2 + u**2) ** 1.5)
    assert _capsule_volume(p0, p1, radius) <= brute + 1e-12
    if length <= r:  # squat: the circumscribed sphere
        np.testing.assert_allclose(p0, p1)


@pytest.mark.parametrize(
    "size", [(0.1, 0.2, 1.0), (1.0, 0.1, 0.2), (0.3, 0.3, 0.3), (0.4, 0.1, 0.1), (0.5, 0.5, 0)]
)
def test_enclosing_capsule_box(size):
    p0, p1, radius = geo.enclosing_capsule("box", size)
    corners = _box_corners(size)
    assert _capsule_contains(p0, p1, radius, corners)
    assert np.max(np_point_segment(corners, p0, p1)) == pytest.approx(radius, abs=1e-9)
    volume = _capsule_volume(p0, p1, radius)
    h = np.array(size) / 2
    for axis in range(3):  # brute force over the axis and the end-cap position
        rho2 = np.sum(np.delete(h, axis) ** 2)
        u = np.linspace(0, h[axis], 20001)
        brute = np.min(2 * np.pi * (rho2 + u**2) * (h[axis] - u) + 4 / 3 * np.pi * (rho2 + u**2) ** 1.5)
        assert volume <= brute + 1e-12
    assert volume <= 4 / 3 * np.pi * np.sum(h**2) ** 1.5  # no larger than the circumscribed sphere
    longest = int(np.argmax(size))  # on the (first) longest axis
    assert abs(p1 - p0)[longest] == pytest.approx(np.linalg.norm(p1 - p0))


@pytest.mark.parametrize(
    "args",
    [("mesh", [1.0]), ("box", [1.0, 2.0]), ("sphere", [-1.0]), ("cylinder", [0.1, 0.2], np.ones((4, 4)))],
)
def test_enclosing_capsule_bad_inputs(args):
    with pytest.raises(InvalidProblemError):
        geo.enclosing_capsule(*args)
