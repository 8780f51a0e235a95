r"""Piecewise polynomials for paths (numpy), and their evaluation as CasADi expressions.

* :func:`cubic_spline`: the coefficients of a C² cubic spline through knots, periodic,
  antiperiodic or natural, in O(K): the second derivatives solve a tridiagonal system (Thomas'
  algorithm), cyclic for a closed spline (Sherman–Morrison on the two corner entries). Both are
  stable here without pivoting: the matrix is strictly diagonally dominant (2(hₖ₋₁ + hₖ) against
  hₖ₋₁ + hₖ off the diagonal).
* :func:`evaluate` and :func:`arc_length`: pieces of any degree, vectorized over pieces.
* :func:`time_maps`: re-timing pieces to a constant speed by C² piecewise quintics σ(t).
* :func:`select` and :func:`horner`: the CasADi side, a piece's constant coefficients chosen by
  the time and evaluated.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from ...exceptions import InvalidProblemError

__all__ = [
    "arc_length",
    "cubic_spline",
    "evaluate",
    "horner",
    "lengths",
    "quintic_hermite",
    "sampled_norms",
    "select",
    "time_maps",
]

#: Interior points per time-map sub-interval at which the speed is checked.
_SPEED_CHECKS = 12
#: Largest number of sub-intervals a piece's time map may be split into.
_MAX_SUBINTERVALS = 1024
#: Points per piece at which the rate |p'| is checked before timing by arc length.
_RATE_CHECKS = 65
#: Sample points per block of vectorized work (bounds the temporaries to some tens of MB).
_BLOCK = 1 << 17
#: Rows up to which :func:`select` is a tree of ``if_else``; above, a binary search (the tree
#: costs ∝ rows per evaluation, the search a constant: they cost the same near 12 rows).
_TREE_ROWS = 12
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(24)


# -- splines ---------------------------------------------------------------------------


def _tridiagonal(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """x with lower[i] x[i−1] + diag[i] x[i] + upper[i] x[i+1] = rhs[i] (Thomas, no pivoting).

    Args:
        lower, diag, upper: The three diagonals, shape (n,) each (lower[0], upper[n−1] unused).
        rhs: Right-hand sides, shape (n, d).
    """
    n, d = rhs.shape
    lo, di, up = lower.tolist(), diag.tolist(), upper.tolist()
    cols = [rhs[:, j].tolist() for j in range(d)]
    cp = [0.0] * n
    m = di[0]
    for y in cols:
        y[0] /= m
    for i in range(1, n):  # forward sweep, in Python floats: O(n) without numpy's per-call cost
        cp[i - 1] = up[i - 1] / m
        m = di[i] - lo[i] * cp[i - 1]
        a = lo[i]
        for y in cols:
            y[i] = (y[i] - a * y[i - 1]) / m
    for i in range(n - 2, -1, -1):
        c = cp[i]
        for y in cols:
            y[i] -= c * y[i + 1]
    return np.array(cols).T.reshape(n, d)


def _cyclic_tridiagonal(
    lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray
) -> np.ndarray:
    """As :func:`_tridiagonal` with the corners lower[0] (row 0, column n−1) and upper[n−1]
    (row n−1, column 0), by Sherman–Morrison: A = T + u vᵀ with u = (γ, 0, …, upper[n−1]),
    v = (1, 0, …, lower[0]/γ), γ = −diag[0]. Needs n >= 3."""
    n = diag.size
    alpha, beta = lower[0], upper[n - 1]
    gamma = -diag[0]
    d = diag.copy()
    d[0] -= gamma
    d[n - 1] -= alpha * beta / gamma
    u = np.zeros((n, 1))
    u[0, 0], u[n - 1, 0] = gamma, beta
    xz = _tridiagonal(lower, d, upper, np.hstack([rhs, u]))
    x, z = xz[:, :-1], xz[:, -1]
    vx = x[0] + alpha / gamma * x[n - 1]
    vz = z[0] + alpha / gamma * z[n - 1]
    return x - np.outer(z, vx / (1 + vz))


def cubic_spline(h: np.ndarray, y: np.ndarray, closed: bool, sign: float = 1.0) -> np.ndarray:
    """Coefficients of a C² cubic spline, shape (n, 4, d): y(u) = a + b u + c u² + d u³ on segment k.

    Args:
        h: Segment lengths (in the spline's parameter), shape (n,), each > 0; n >= 3 if closed.
        y: Values at the n + 1 knots, shape (n + 1, d). For a closed spline y[n] = sign·y[0].
        closed: Periodic conditions (y, y', y'' at the end = sign × at the start), else natural.
        sign: +1 (periodic) or −1 (antiperiodic), closed splines only.
    """
    n, d = h.size, y.shape[1]
    slope = (y[1:] - y[:-1]) / h[:, None]  # (n, d)
    M = np.zeros((n + 1, d))  # second derivatives at the knots
    if closed:  # row i: h[i−1] M[i−1] + 2(h[i−1] + h[i]) M[i] + h[i] M[i+1] = 6 (slope[i] − slope[i−1])
        hp = np.roll(h, 1)  # h[i−1], the wrap h[n−1] for i = 0
        lower, upper = hp.copy(), h.copy()
        lower[0] *= sign
        upper[n - 1] *= sign
        slope_prev = np.roll(slope, 1, axis=0)
        slope_prev[0] *= sign
        M[:n] = _cyclic_tridiagonal(lower, 2 * (hp + h), upper, 6 * (slope - slope_prev))
        M[n] = sign * M[0]
    elif n > 1:  # M[0] = M[n] = 0
        M[1:n] = _tridiagonal(h[:-1], 2 * (h[:-1] + h[1:]), h[1:], 6 * (slope[1:] - slope[:-1]))
    hh = h[:, None]
    a = y[:-1]
    b = slope - hh * (2 * M[:-1] + M[1:]) / 6
    c = M[:-1] / 2
    dd = (M[1:] - M[:-1]) / (6 * hh)
    return np.stack([a, b, c, dd], axis=1)


# -- evaluation (numpy) -----------------------------------------------------------------


def evaluate(coefs: np.ndarray, u: np.ndarray, order: int = 0) -> np.ndarray:
    """The order-th derivative of polynomials at local parameters.

    Args:
        coefs: Power-basis coefficients, shape (P, degree + 1, d).
        u: Parameters, shape (P,) or (P, Q) (Q points on each polynomial).
        order: The derivative, >= 0.

    Returns:
        Shape u.shape + (d,).
    """
    P, k, d = coefs.shape
    shape = (P, *(1,) * (u.ndim - 1), d)
    if order >= k:
        return np.zeros((*u.shape, d))
    powers = np.arange(order, k)
    factor = np.ones(powers.size)
    for j in range(order):
        factor *= powers - j
    c = coefs[:, order:] * factor[None, :, None]
    uu = u[..., None]
    out = np.broadcast_to(c[:, -1].reshape(shape), (*u.shape, d))
    for i in range(c.shape[1] - 2, -1, -1):
        out = c[:, i].reshape(shape) + uu * out
    return out


def _blocks(n: int, per_item: int):
    """Slices of range(n) holding about _BLOCK sample points each (``per_item`` per item)."""
    step = max(1, _BLOCK // max(1, per_item))
    return (slice(lo, min(n, lo + step)) for lo in range(0, n, step))


def arc_length(coefs: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """∫₀^σ |p'(r)| dr for each piece (P, degree + 1, d) at its σ (P,) (24-point Gauss–Legendre)."""
    r = sigma[:, None] * (1 + _GAUSS_X[None, :]) / 2  # (P, 24)
    speed = np.linalg.norm(evaluate(coefs, r, 1), axis=2)
    return sigma / 2 * (speed @ _GAUSS_W)


def lengths(coefs: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The arc length of each piece (P, degree + 1, d) over its parameter range [0, h] (P,)."""
    out = np.empty(h.size)
    for b in _blocks(h.size, _GAUSS_X.size):
        out[b] = arc_length(coefs[b], h[b])
    return out


def sampled_norms(
    coefs: np.ndarray, h: np.ndarray, samples: int, order: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """The least and the mean norm of each piece's order-th derivative at ``samples`` evenly
    spaced points of [0, h], shapes (P,) and (P,)."""
    u = np.linspace(0, 1, samples)
    low, mean = np.empty(h.size), np.empty(h.size)
    for b in _blocks(h.size, samples):
        norms = np.linalg.norm(evaluate(coefs[b], u[None, :] * h[b, None], order), axis=2)
        low[b], mean[b] = norms.min(axis=1), norms.mean(axis=1)
    return low, mean


def quintic_hermite(dt, s0, s1) -> np.ndarray:
    """Coefficients (P, 6) of the quintics on [0, dt] with values/1st/2nd derivatives s0 → s1.

    Args:
        dt: Length of each interval, a scalar or shape (P,).
        s0, s1: Shape (P, 3): (value, first, second derivative) at each interval's start and end.
    """
    f0, d0, c0 = s0.T
    f1, d1, c1 = s1.T
    A = f1 - (f0 + d0 * dt + c0 * dt**2 / 2)
    B = d1 - (d0 + c0 * dt)
    C = c1 - c0
    a3 = (20 * A - 8 * B * dt + C * dt**2) / (2 * dt**3)
    a4 = (-30 * A + 14 * B * dt - 2 * C * dt**2) / (2 * dt**4)
    a5 = (12 * A - 6 * B * dt + C * dt**2) / (2 * dt**5)
    return np.stack([f0, d0, c0 / 2, a3, a4, a5], axis=1)


# -- re-timing to a constant speed ------------------------------------------------------


def time_maps(
    coefs: np.ndarray,
    h: np.ndarray,
    dt: np.ndarray,
    v: float,
    tol: float,
    where: Callable[[int], str],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quintics σ(u) that re-time each piece to the constant speed v.

    Piece k's polynomial ``coefs[k]`` in its parameter σ ∈ [0, h[k]] has arc length v·dt[k]. Its
    time span [0, dt[k]] is split into sub-intervals, each halved until |p'(σ(u))| σ'(u) = v to
    ``tol / 2`` relative at 12 interior points (the margin covers the maximum between the
    samples). σ, σ' and σ'' are exact at the sub-interval ends, so x(t) = p(σ(t)) is C² inside
    a piece.

    Args:
        coefs: The pieces, shape (n, degree + 1, d).
        h: Their parameter ranges, shape (n,).
        dt: Their durations, shape (n,).
        v: The speed.
        tol: The relative speed tolerance.
        where: Names piece k in an error message ("between waypoints 2 and 3").

    Returns:
        For every sub-interval, in the order of the pieces and of time: its piece (M,), its start
        time within the piece (M,) and its quintic (M, 6) in the time since that start.

    Raises:
        InvalidProblemError: A piece that (nearly) stops: its rate |p'| falls below 1e-3 of its
            mean, or the speed cannot be matched with 1024 sub-intervals.
    """
    low, mean = sampled_norms(coefs, h, _RATE_CHECKS, 1)
    stops = np.flatnonzero(low < 1e-3 * mean)
    if stops.size:
        raise InvalidProblemError(
            f"the path nearly stops {where(int(stops[0]))} (it doubles back on itself), so it cannot "
            "be timed by arc length; move or remove waypoints, or give times="
        )
    parts = [_time_map_block(coefs[b], h[b], dt[b], v, tol, b.start, where) for b in _blocks(h.size, 64)]
    a, b, c = (np.concatenate(p) for p in zip(*parts, strict=True))
    return a, b, c


def _sigma_at(coefs, h, t, dt, v) -> np.ndarray:
    """σ with arc length ℓ(σ) = v t on each node's piece (Newton from the chordal share t/dt)."""
    target = v * t
    sig = t / dt * h
    free = (t > 0) & (t < dt)  # the ends are exact: σ = 0 and σ = h
    sig = np.where(t >= dt, h, sig)
    idx = np.flatnonzero(free)
    for _ in range(50):
        if idx.size == 0:
            break
        c, s = coefs[idx], sig[idx]
        speed = np.linalg.norm(evaluate(c, s, 1), axis=1)
        step = (arc_length(c, s) - target[idx]) / speed
        sig[idx] = s - step
        idx = idx[np.abs(step) > 1e-15 * h[idx]]
    return sig


def _time_map_block(coefs, h, dt, v, tol, first, where):
    """:func:`time_maps` for a block of pieces (``first`` is the index of the block's first)."""
    n = h.size
    nodes = [np.array([0.0, dt[k]]) for k in range(n)]
    todo = np.arange(n)
    out_piece, out_start, out_q = [], [], []
    while todo.size:
        sizes = np.array([nodes[k].size for k in todo])
        piece = np.repeat(todo, sizes)
        t = np.concatenate([nodes[k] for k in todo])
        sig = _sigma_at(coefs[piece], h[piece], t, dt[piece], v)
        p1, p2 = evaluate(coefs[piece], sig, 1), evaluate(coefs[piece], sig, 2)
        n1 = np.linalg.norm(p1, axis=1)
        s2 = -(v**2) * np.einsum("ij,ij->i", p1, p2) / n1**4  # σ'' = d/dt (v / |p'(σ)|)
        S = np.stack([sig, v / n1, s2], axis=1)  # σ' so that |p'| σ' = v
        inner = np.flatnonzero(piece[:-1] == piece[1:])  # node i starts an interval
        du = t[inner + 1] - t[inner]
        q = quintic_hermite(du, S[inner], S[inner + 1])
        uu = np.linspace(0, 1, _SPEED_CHECKS + 2)[1:-1][None, :] * du[:, None]  # (M, 12)
        qc = q[:, :, None]
        sg, sd = evaluate(qc, uu)[..., 0], evaluate(qc, uu, 1)[..., 0]
        speed = np.linalg.norm(evaluate(coefs[piece[inner]], sg, 1), axis=2) * sd
        err = np.where(sd > 0, np.abs(speed / v - 1), np.inf).max(axis=1)
        bad = err > tol / 2  # a margin for the maximum between the samples
        owner = piece[inner]
        redo = np.unique(owner[bad])
        done = ~np.isin(owner, redo)
        out_piece.append(owner[done])
        out_start.append(t[inner][done])
        out_q.append(q[done])
        for k in redo:
            mine = owner == k
            mids = (t[inner][mine] + du[mine] / 2)[bad[mine]]
            nodes[k] = np.sort(np.concatenate([nodes[k], mids]))
            if nodes[k].size > _MAX_SUBINTERVALS + 1:
                raise InvalidProblemError(
                    f"the path (nearly) stops {where(first + int(k))}, so it cannot be timed by "
                    "arc length; move or add waypoints, or give times="
                )
        todo = redo
    piece, start, q = np.concatenate(out_piece), np.concatenate(out_start), np.vstack(out_q)
    order = np.lexsort((start, piece))
    return piece[order] + first, start[order], q[order]


# -- CasADi ----------------------------------------------------------------------------


def select(tau: ca.SX, starts: np.ndarray, rows: np.ndarray) -> ca.SX:
    """rows[j] (constant) where starts[j] <= tau < starts[j+1]; the first/last row outside.

    Up to 12 rows, a balanced tree of ``if_else`` (depth log₂ of the number of rows): exact, and
    CasADi's reverse mode on it takes linear time (on a chain of P nested ``if_else`` it takes
    time ∝ P²). An SX expression evaluates every
    branch, so the tree costs time ∝ rows at every evaluation; above 12 rows the row is found by
    binary search instead, in two CasADi linear interpolants called from the expression (call
    nodes of the SX graph, O(log rows) each): the first maps tau to a fractional index whose
    floor is off by at most one (rounding), corrected by comparing tau with the starts; the
    second returns the row at that integer index (exactly: its weights are 1 and 0). The rows'
    derivative with respect to tau is zero (floor), as the tree's is.

    Args:
        tau: The time, an SX scalar.
        starts: Strictly increasing, shape (P,).
        rows: Shape (P, w).
    """
    P = len(starts)
    if P <= _TREE_ROWS:

        def node(lo: int, hi: int) -> ca.SX:
            if hi - lo == 1:
                return ca.SX(ca.DM(rows[lo]))
            mid = (lo + hi) // 2
            return ca.if_else(tau >= starts[mid], node(mid, hi), node(lo, mid))

        return node(0, P)
    starts = np.asarray(starts, dtype=float)
    end = 2 * starts[-1] - starts[-2]  # any time after the last start
    opts = {"lookup_mode": ["binary"]}
    index = ca.interpolant(
        "index", "linear", [np.append(starts, end).tolist()], np.arange(P + 1.0).tolist(), opts
    )
    table = np.column_stack([starts, np.append(starts[1:], end), rows])
    row = ca.interpolant(
        "row", "linear", [np.arange(P, dtype=float).tolist()], table.reshape(-1).tolist(), opts
    )
    k = ca.fmin(ca.fmax(ca.floor(index(tau)), 0), P - 1)
    near = row(k)
    k = k - ca.logic_and(tau < near[0], k > 0) + ca.logic_and(tau >= near[1], k < P - 1)
    return row(k)[2:]


def horner(coefs: ca.SX, u: ca.SX, degree: int, d: int = 1) -> ca.SX:
    """Σ_i coefs[i·d:(i+1)·d] u^i for a flat SX vector of (degree + 1)·d coefficients."""
    out = coefs[degree * d : (degree + 1) * d]
    for i in range(degree - 1, -1, -1):
        out = coefs[i * d : (i + 1) * d] + u * out
    return out
