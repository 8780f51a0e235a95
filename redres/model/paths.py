r"""Paths from data: C² cubic splines through waypoints, as tasks (closed or open, 2-D or 3-D).

A :class:`PathTask` is a :class:`~redres.Task` whose x(t) is a cubic spline through given
waypoints p₀ … p_{K−1}, written as one CasADi ``SX`` expression of t (piecewise polynomials
selected by ``if_else``), so the model differentiates it exactly: ẋ(t) is the spline's own
derivative, not a finite difference.

**Geometry.** The spline is built in the chordal parameter s (knot spacing hₖ = |pₖ₊₁ − pₖ|):
periodic (C² across every knot, the last point joined back to the first) for a closed path,
natural (x'' = 0 at both ends) for an open one.

**Timing.**

* By arc length (the default): x(t) = p(σ(t)) on each segment, with σ(t) the inverse of the
  segment's arc-length function, so the speed |ẋ| is the constant v = L / T. σ(t) is a quintic
  Hermite interpolant of the exact inverse (values, first and second derivatives matched at
  sub-knots, so x(t) stays C²); each segment is split until the speed deviates from v by at most
  ``speed_tolerance`` (relative, default 1e-6; the sub-intervals are refined until 12 samples
  inside each are within half of it).
* By given times t₀ < t₁ < …: the spline is built directly in t with these knots (piecewise
  cubic in t), and the speed is whatever the data imply.

A closed path wraps t modulo its period T (τ = t − T⌊(t − t₀)/T⌋), so it is valid for any
number of cycles; an open path extends its end polynomials outside [t₀, t₀ + duration].

**Orientations** (optional, for 3-D paths) are interpolated on SO(3) by a C² cubic spline of
sign-consistent unit quaternions (periodic, or antiperiodic when the loop's quaternions close
with the opposite sign) at the position's knot times, normalized and turned into R(t); the
result is a :class:`~redres.PoseTask`. R(t) is orthonormal to rounding for every t.

**Cost.** The expression grows with the number of pieces (:attr:`PathTask.pieces`), and the
model evaluates it at every RK4 stage. Measured with a 3-link PlanarArm, N = 100, solve_direct
(2 shared cores): a loop through 8 waypoints (80 pieces) 1.5 s, through 200 waypoints (200
pieces) 4.7 s, against 0.77 s for a :class:`~redres.Circle`. Thin out dense data first.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from .. import _checks
from ..exceptions import FileFormatError, InvalidProblemError
from .tasks import PoseTask, Task

__all__ = ["PathTask"]

#: Interior points per time-map sub-interval at which the speed is checked.
_SPEED_CHECKS = 12
#: Largest number of sub-intervals a segment's time map may be split into.
_MAX_SUBINTERVALS = 1024
_GAUSS_X, _GAUSS_W = np.polynomial.legendre.leggauss(24)
_CSV_COLUMNS = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")


# -- splines (numpy) -------------------------------------------------------------------


def _spline(h: np.ndarray, y: np.ndarray, closed: bool, sign: float = 1.0) -> np.ndarray:
    """Coefficients of a C² cubic spline, shape (n, 4, d): y(u) = a + b u + c u² + d u³ on segment k.

    Args:
        h: Segment lengths (in the spline's parameter), shape (n,), each > 0.
        y: Values at the n + 1 knots, shape (n + 1, d). For a closed spline y[n] = sign·y[0].
        closed: Periodic conditions (y, y', y'' at the end = sign × at the start), else natural.
        sign: +1 (periodic) or −1 (antiperiodic), closed splines only.
    """
    n, d = h.size, y.shape[1]
    slope = (y[1:] - y[:-1]) / h[:, None]  # (n, d)
    M = np.zeros((n + 1, d))  # second derivatives at the knots
    if closed:
        A = np.zeros((n, n))
        rhs = np.zeros((n, d))
        for i in range(n):
            hp, hn = h[i - 1], h[i]  # h[-1] is the last segment: the wrap
            A[i, i] += 2 * (hp + hn)
            A[i, i - 1 if i > 0 else n - 1] += hp * (1.0 if i > 0 else sign)
            A[i, i + 1 if i < n - 1 else 0] += hn * (1.0 if i < n - 1 else sign)
            slope_prev = slope[i - 1] * (1.0 if i > 0 else sign)
            rhs[i] = 6 * (slope[i] - slope_prev)
        M[:n] = np.linalg.solve(A, rhs)
        M[n] = sign * M[0]
    elif n > 1:
        A = np.zeros((n - 1, n - 1))
        for i in range(1, n):
            A[i - 1, i - 1] = 2 * (h[i - 1] + h[i])
            if i > 1:
                A[i - 1, i - 2] = h[i - 1]
            if i < n - 1:
                A[i - 1, i] = h[i]
        M[1:n] = np.linalg.solve(A, 6 * (slope[1:] - slope[:-1]))
    hh = h[:, None]
    a = y[:-1]
    b = slope - hh * (2 * M[:-1] + M[1:]) / 6
    c = M[:-1] / 2
    dd = (M[1:] - M[:-1]) / (6 * hh)
    return np.stack([a, b, c, dd], axis=1)


def _cubic(coefs: np.ndarray, u: np.ndarray, order: int = 0) -> np.ndarray:
    """The order-th derivative of cubics (P, 4, d) at local parameters u (P,), shape (P, d)."""
    a, b, c, d = (coefs[:, i] for i in range(4))
    u = u[:, None]
    if order == 0:
        return a + u * (b + u * (c + u * d))
    if order == 1:
        return b + u * (2 * c + 3 * u * d)
    if order == 2:
        return 2 * c + 6 * u * d
    return 6 * d + 0 * u


def _quintic_hermite(dt, s0, s1) -> np.ndarray:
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


def _quintic(coefs: np.ndarray, u: np.ndarray, order: int = 0) -> np.ndarray:
    """The order-th derivative (0 or 1) of quintics (P, 6) at u (P,)."""
    if order == 0:
        return np.polynomial.polynomial.polyval(u, coefs.T, tensor=False)
    powers = np.arange(1, 6)
    return np.polynomial.polynomial.polyval(u, (coefs[:, 1:] * powers).T, tensor=False)


def _arc_length(coefs: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """∫₀^σ |p'(r)| dr for one segment's cubic (4, d) at each σ (P,) (24-point Gauss–Legendre)."""
    r = sigma[:, None] * (1 + _GAUSS_X[None, :]) / 2  # (P, 24)
    dp = _cubic(np.repeat(coefs[None], r.size, axis=0), r.reshape(-1), 1)
    speed = np.linalg.norm(dp, axis=1).reshape(r.shape)
    return sigma / 2 * (speed @ _GAUSS_W)


def _time_map(coefs: np.ndarray, h: float, dt: float, v: float, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Quintics σ(u) that re-time one segment to the constant speed v.

    The segment's cubic ``coefs`` (4, d) in its chordal parameter σ ∈ [0, h] has arc length
    v·dt. Its time span [0, dt] is split into sub-intervals, each halved until
    |p'(σ(u))| σ'(u) = v to ``tol / 2`` relative at 12 interior points (the margin covers the
    maximum between the samples).

    Returns:
        The sub-intervals' start times (M,) (local, from 0) and their quintics (M, 6) in the
        time since each start.
    """
    nodes = np.array([0.0, dt])
    while nodes.size <= _MAX_SUBINTERVALS + 1:
        target = v * nodes
        sig = target / (v * dt) * h
        for _ in range(50):  # Newton on ℓ(σ) = target
            speed = np.linalg.norm(_cubic(np.repeat(coefs[None], sig.size, 0), sig, 1), axis=1)
            step = (_arc_length(coefs, sig) - target) / speed
            step[[0, -1]] = 0.0
            sig = sig - step
            if np.abs(step).max() <= 1e-15 * h:
                break
        sig[0], sig[-1] = 0.0, h
        cc = np.repeat(coefs[None], sig.size, 0)
        p1, p2 = _cubic(cc, sig, 1), _cubic(cc, sig, 2)
        n1 = np.linalg.norm(p1, axis=1)
        s1 = v / n1  # σ' so that |p'| σ' = v
        s2 = -(v**2) * np.einsum("ij,ij->i", p1, p2) / n1**4  # σ'' = d/dt (v / |p'(σ)|)
        S = np.stack([sig, s1, s2], axis=1)
        du = np.diff(nodes)
        q = _quintic_hermite(du, S[:-1], S[1:])
        M = du.size
        piece = np.repeat(np.arange(M), _SPEED_CHECKS)
        u = np.tile(np.linspace(0, 1, _SPEED_CHECKS + 2)[1:-1], M) * du[piece]
        sg, sd = _quintic(q[piece], u), _quintic(q[piece], u, 1)
        speed = np.linalg.norm(_cubic(np.repeat(coefs[None], u.size, 0), sg, 1), axis=1) * sd
        err = np.where(sd > 0, np.abs(speed / v - 1), np.inf).reshape(M, _SPEED_CHECKS).max(axis=1)
        bad = err > tol / 2  # a margin for the maximum between the samples
        if not bad.any():
            return nodes[:-1], q
        nodes = np.sort(np.concatenate([nodes, (nodes[:-1] + du / 2)[bad]]))
    raise InvalidProblemError(
        "the spline through the waypoints (nearly) stops inside a segment, so it cannot be timed by "
        "arc length; move or add waypoints, or give times="
    )


def _select(tau: ca.SX, starts: np.ndarray, rows: np.ndarray) -> ca.SX:
    """rows[j] (constant) where starts[j] <= tau < starts[j+1]; the first/last row outside.

    A balanced tree of ``if_else`` (depth log₂ of the number of rows): exact, and CasADi's
    reverse mode on it takes linear time (on a chain of P nested ``if_else`` it takes time
    ∝ P², measured: 3.1 s against 0.1 s for P = 800 rows).
    """

    def node(lo: int, hi: int) -> ca.SX:
        if hi - lo == 1:
            return ca.SX(ca.DM(rows[lo]))
        mid = (lo + hi) // 2
        return ca.if_else(tau >= starts[mid], node(mid, hi), node(lo, mid))

    return node(0, len(starts))


def _horner(coefs: ca.SX, u: ca.SX, degree: int, d: int = 1) -> ca.SX:
    """Σ_i coefs[i·d:(i+1)·d] u^i for a flat SX vector of (degree + 1)·d coefficients."""
    out = coefs[degree * d : (degree + 1) * d]
    for i in range(degree - 1, -1, -1):
        out = coefs[i * d : (i + 1) * d] + u * out
    return out


# -- rotations ------------------------------------------------------------------------


def _matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    tr = np.trace(R)
    i = int(np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]]))
    if i == 0:
        w = np.sqrt(1 + tr) / 2
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)]
    else:
        j, k = (i % 3) + 1, ((i + 1) % 3) + 1  # cyclic (i, j, k) among 1..3
        a = np.sqrt(1 + 2 * R[i - 1, i - 1] - tr) / 2
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (R[k - 1, j - 1] - R[j - 1, k - 1]) / (4 * a)
        q[i] = a
        q[j] = (R[j - 1, i - 1] + R[i - 1, j - 1]) / (4 * a)
        q[k] = (R[k - 1, i - 1] + R[i - 1, k - 1]) / (4 * a)
    q = np.array(q)
    return q / np.linalg.norm(q)


def _quaternion_to_matrix(q):
    """R(q) for a nonzero quaternion (w, x, y, z), normalized inside (SX or numpy)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    n2 = w * w + x * x + y * y + z * z
    rows = [
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ]
    if isinstance(w, ca.SX):
        return ca.vertcat(*[ca.horzcat(*r) for r in rows]) / n2
    return np.array(rows, dtype=float) / n2


def _orientations(value, K: int) -> np.ndarray:
    """Validated orientations: (K, 3, 3) rotation matrices or (K, 4) quaternions -> (K, 4) unit."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidProblemError(f"orientations must be an array of numbers: {e}") from e
    if a.shape == (K, 3, 3):
        if not np.all(np.isfinite(a)):
            raise InvalidProblemError("orientations must be finite (no NaN or inf)")
        for i, R in enumerate(a):
            if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
                raise InvalidProblemError(
                    f"orientations[{i}] is not a rotation matrix (orthonormal, det = +1)"
                )
        return np.array([_matrix_to_quaternion(R) for R in a])
    if a.shape == (K, 4):
        if not np.all(np.isfinite(a)):
            raise InvalidProblemError("orientations must be finite (no NaN or inf)")
        norms = np.linalg.norm(a, axis=1)
        if np.any(norms < 1e-12):
            i = int(np.argmin(norms))
            raise InvalidProblemError(f"orientations[{i}] is a zero quaternion; give (w, x, y, z) of norm 1")
        return a / norms[:, None]
    raise InvalidProblemError(
        f"orientations must have shape ({K}, 3, 3) (rotation matrices) or ({K}, 4) "
        f"(quaternions w, x, y, z), one per waypoint; got shape {a.shape}"
    )


# -- the task -------------------------------------------------------------------------


class PathTask(Task):
    r"""A path through waypoints: a C² cubic spline, timed by arc length or by given times.

    Build one with :meth:`from_waypoints` (which also takes orientations) or :meth:`from_csv`;
    the constructor takes the same arguments as :meth:`from_waypoints` without orientations.
    See the module docstring for the construction.

    Args:
        points: Waypoints [length units], shape (K, 2) or (K, 3); K >= 3 for a closed path,
            K >= 2 for an open one; no two consecutive points equal (nor the last and the first
            of a closed path — except that a closed path whose last point repeats the first
            exactly, within 1e-12 of the path's size, has that duplicate dropped, and its time,
            if times are given, is the return time).
        period: Closed: the time T > 0 [s] of one loop. Open: the duration [s] of the path.
            May be None when ``times`` fixes it (it must agree with them if given).
        closed: A closed loop (periodic spline; the last point connects back to the first) or
            an open path (natural spline).
        times: None (constant speed along the spline) or the time [s] of each waypoint, shape
            (K,) strictly increasing; a closed path may also give the return time as a (K+1)-th
            entry (else it is ``times[0] + period``). The path starts at t₀ = ``times[0]``
            (t₀ = 0 without times).
        name: A label for reports.
        speed_tolerance: Relative uniformity of the speed under arc-length timing.

    Attributes:
        waypoints: The waypoints, shape (K, dim) (without a dropped duplicate), read-only.
        closed: Whether the path is a loop.
        knot_times: The time of each waypoint [s]; for a closed path one more entry, the return
            time t₀ + T. Read-only.
        duration: Time of one loop (closed) or of the whole path (open) [s].
        length: Arc length of the spline (one loop) [length units], by Gauss–Legendre.
        speed: The constant speed L / duration [length units/s] under arc-length timing; None
            when times are given.
        pieces: Number of polynomial pieces in x(t) (segments × time-map sub-intervals).
        quaternions: The sign-consistent unit quaternions (w, x, y, z) at the waypoints, shape
            (K, 4), when orientations were given (see :meth:`from_waypoints`), else None.
    """

    def __init__(
        self,
        points,
        period: float | None = None,
        closed: bool = True,
        times=None,
        name: str = "path",
        speed_tolerance: float = 1e-6,
        *,
        _orientations=None,
    ):
        self.closed = bool(closed)
        P, T, tk, quats = self._validate(points, period, self.closed, times, _orientations)
        self.waypoints = _checks.frozen(P)
        self.quaternions = None if quats is None else _checks.frozen(quats)
        tol = _checks.scalar("speed_tolerance", speed_tolerance, minimum=0, strict=True)
        K = P.shape[0]
        Y = np.vstack([P, P[:1]]) if self.closed else P
        chord = np.linalg.norm(np.diff(Y, axis=0), axis=1)
        if tk is None:  # arc length: chordal spline in σ, then re-timed
            coefs = _spline(chord, Y, self.closed)
            seg_len = np.array([_arc_length(c, np.array([h]))[0] for c, h in zip(coefs, chord, strict=True)])
            self.length = float(seg_len.sum())
            self.speed = self.length / T
            tk = np.concatenate([[0.0], np.cumsum(seg_len) / self.speed])
            tk[-1] = T  # exact, so the loop closes at the period
            u = np.linspace(0, 1, 65)
            for k, (c, h) in enumerate(zip(coefs, chord, strict=True)):
                rate = np.linalg.norm(_cubic(np.repeat(c[None], u.size, 0), u * h, 1), axis=1)
                if rate.min() < 1e-3 * rate.mean():  # |dp/dσ| ≈ 1 for a chordal spline
                    raise InvalidProblemError(
                        f"the spline nearly stops between waypoints {k} and {(k + 1) % K} (it doubles "
                        "back on itself), so it cannot be timed by arc length; move or remove "
                        "waypoints, or give times="
                    )
            maps = [
                _time_map(c, h, dt, self.speed, tol)
                for c, h, dt in zip(coefs, chord, np.diff(tk), strict=True)
            ]
            starts = np.concatenate([tk[k] + m[0] for k, m in enumerate(maps)])
            self._map = (starts, np.vstack([m[1] for m in maps]))
        else:
            coefs = _spline(np.diff(tk), Y, self.closed)
            self.length = float(
                sum(_arc_length(c, np.array([h]))[0] for c, h in zip(coefs, np.diff(tk), strict=True))
            )
            self.speed = None
            self._map = None
        self._coefs = coefs  # (segments, 4, d), local variable σ (arc-length timing) or t − tₖ
        self.knot_times = _checks.frozen(np.asarray(tk, dtype=float))
        self.duration = float(tk[-1] - tk[0])
        self.pieces = len(coefs) if self._map is None else len(self._map[0])
        t0 = float(tk[0])

        def position(t):
            tau = t - self.duration * ca.floor((t - t0) / self.duration) if self.closed else t
            return self._expression(tau)

        super().__init__(position, period=self.duration if self.closed else None, name=name)

    # -- construction ----------------------------------------------------------------

    @staticmethod
    def _validate(points, period, closed, times, orientations):
        try:
            P = np.array(points, dtype=float)
        except (TypeError, ValueError) as e:
            raise InvalidProblemError(
                f"points must be an array of numbers, shape (K, 2) or (K, 3): {e}"
            ) from e
        if P.ndim != 2 or P.shape[1] not in (2, 3):
            raise InvalidProblemError(
                f"points must have shape (K, 2) or (K, 3), one waypoint per row; got shape {P.shape}"
            )
        if not np.all(np.isfinite(P)):
            row = int(np.flatnonzero(~np.all(np.isfinite(P), axis=1))[0])
            raise InvalidProblemError(f"points must be finite; row {row} is {P[row].tolist()}")
        if orientations is not None and P.shape[1] != 3:
            raise InvalidProblemError("orientations need 3-D waypoints, shape (K, 3)")
        quats = None if orientations is None else _orientations(orientations, P.shape[0])
        tv = None
        if times is not None:
            try:
                tv = np.array(times, dtype=float).reshape(-1) if np.ndim(times) == 1 else None
            except (TypeError, ValueError) as e:
                raise InvalidProblemError(f"times must be a vector of numbers: {e}") from e
            if tv is None:
                raise InvalidProblemError(f"times must be a vector, got shape {np.shape(times)}")
            if not np.all(np.isfinite(tv)):
                raise InvalidProblemError(f"times must be finite, got {tv.tolist()}")
        scale = max(1.0, float(np.abs(P).max())) if P.size else 1.0
        if closed and P.shape[0] >= 2 and np.abs(P[-1] - P[0]).max() <= 1e-12 * scale:
            if tv is not None and tv.size == P.shape[0] + 1:
                raise InvalidProblemError(
                    "the last waypoint repeats the first (the return point), so times may have one "
                    f"entry per waypoint ({P.shape[0]}) but not {tv.size}"
                )
            if quats is not None and abs(abs(quats[-1] @ quats[0]) - 1) > 1e-9:
                raise InvalidProblemError(
                    "the last waypoint repeats the first (the return point) but its orientation differs"
                )
            P = P[:-1]
            quats = None if quats is None else quats[:-1]
        K, kmin = P.shape[0], 3 if closed else 2
        if K < kmin:
            kind = "closed" if closed else "open"
            raise InvalidProblemError(f"a {kind} path needs at least {kmin} distinct waypoints, got {K}")
        Y = np.vstack([P, P[:1]]) if closed else P
        gaps = np.linalg.norm(np.diff(Y, axis=0), axis=1)
        if np.any(gaps <= 1e-12 * scale):
            i = int(np.flatnonzero(gaps <= 1e-12 * scale)[0])
            j = (i + 1) % K
            raise InvalidProblemError(
                f"waypoints {i} and {j} are equal ({P[i].tolist()}): consecutive waypoints must differ"
            )
        if tv is None:
            if period is None:
                what = "the time of one loop" if closed else "the duration of the path"
                raise InvalidProblemError(f"period ({what}) is required when times are not given")
            T = _checks.scalar("period", period, minimum=0, strict=True)
            return P, T, None, quats
        sizes = (K, K + 1) if closed else (K,)
        if tv.size not in sizes:
            allowed = " or ".join(str(s) for s in sizes)
            raise InvalidProblemError(f"times must have {allowed} entries for {K} waypoints, got {tv.size}")
        if np.any(np.diff(tv) <= 0):
            i = int(np.flatnonzero(np.diff(tv) <= 0)[0])
            raise InvalidProblemError(
                f"times must be strictly increasing; times[{i}] = {tv[i]} >= times[{i + 1}] = {tv[i + 1]}"
            )
        if closed and tv.size == K:
            if period is None:
                raise InvalidProblemError(
                    "a closed path with one time per waypoint needs period (or the return time as "
                    "an extra entry of times)"
                )
            T = _checks.scalar("period", period, minimum=0, strict=True)
            if tv[0] + T <= tv[-1]:
                raise InvalidProblemError(
                    f"period {T} is too short: the last waypoint is at {tv[-1] - tv[0]} s after the first"
                )
            tv = np.append(tv, tv[0] + T)
        T = float(tv[-1] - tv[0])
        if period is not None:
            given = _checks.scalar("period", period, minimum=0, strict=True)
            if abs(given - T) > 1e-12 * max(1.0, abs(T)):
                what = "loop time" if closed else "duration"
                raise InvalidProblemError(f"period {given} disagrees with the {what} {T} that times give")
        return P, T, tv, quats

    def _expression(self, tau: ca.SX) -> ca.SX:
        """x(τ) for τ already wrapped into one period (closed paths)."""
        n, d = self._coefs.shape[0], self._coefs.shape[2]
        tk = np.asarray(self.knot_times[:n])
        seg = _select(tau, tk, np.hstack([tk[:, None], self._coefs.reshape(n, 4 * d)]))
        if self._map is None:
            sigma = tau - seg[0]
        else:
            starts, q = self._map
            tm = _select(tau, starts, np.hstack([starts[:, None], q]))
            sigma = _horner(tm[1:], tau - tm[0], 5)
        return _horner(seg[1:], sigma, 3, d)

    # -- constructors ----------------------------------------------------------------

    @classmethod
    def from_waypoints(
        cls,
        points,
        period: float | None = None,
        closed: bool = True,
        times=None,
        orientations=None,
        name: str = "path",
        speed_tolerance: float = 1e-6,
    ) -> PathTask | PoseTask:
        r"""A path through waypoints, with optional orientations.

        Args:
            points, period, closed, times, name, speed_tolerance: As for :class:`PathTask`.
            orientations: None, or one orientation per waypoint: rotation matrices, shape
                (K, 3, 3) (orthonormal to 1e-6, det +1), or quaternions (w, x, y, z), shape
                (K, 4) (any sign, normalized here). 3-D points only. Interpolated by a C²
                spline of sign-consistent unit quaternions at the knot times, normalized:
                R(t) passes through each given orientation at its waypoint's time and is
                orthonormal for every t.

        Returns:
            A :class:`PathTask`, or with orientations a :class:`~redres.PoseTask` whose
            ``translation`` is the PathTask (and whose period is the loop time when closed).

        Raises:
            InvalidProblemError: Wrong shapes, NaN, equal consecutive waypoints, too few
                waypoints, times not increasing or disagreeing with period, orientations that
                are not rotations or that turn too fast between two waypoints (the quaternion
                spline would pass near zero).
        """
        path = cls(points, period, closed, times, name, speed_tolerance, _orientations=orientations)
        if path.quaternions is None:
            return path
        return PoseTask(path, path._rotation_expression(), name=name)

    @classmethod
    def from_csv(
        cls,
        path: str | os.PathLike,
        period: float | None = None,
        closed: bool = True,
        columns: Sequence[str] | None = None,
        delimiter: str = ",",
        name: str | None = None,
        speed_tolerance: float = 1e-6,
    ) -> PathTask | PoseTask:
        """A path from a CSV file of waypoints, one per row.

        Columns are named by a header row or by ``columns``: ``x``, ``y`` (required), ``z``
        (a 3-D path), ``t`` (the waypoint times [s]; else arc-length timing) and ``qw``,
        ``qx``, ``qy``, ``qz`` (all four or none: orientations, giving a PoseTask). Without a
        header and without ``columns``, 2 columns are x, y and 3 are x, y, z. Blank lines and
        lines starting with ``#`` are skipped. For a closed path with a ``t`` column, a last row
        that repeats the first point carries the return time; else ``period`` gives it.

        Args:
            path: The file.
            period: As for :meth:`from_waypoints` (not needed when the times fix it).
            closed: A closed loop or an open path.
            columns: The names of the file's columns, in order (for a file without a header,
                or to override it).
            delimiter: The cell separator.
            name: A label (default: the file's stem).
            speed_tolerance: As for :class:`PathTask`.

        Raises:
            FileFormatError: A missing file, an unknown or repeated column name, a row with the
                wrong number of cells, a cell that is not a finite number, no data rows.
            InvalidProblemError: Data that :meth:`from_waypoints` refuses.
        """
        p = Path(path)
        try:
            with p.open(newline="") as f:
                rows = [
                    (i + 1, r)
                    for i, r in enumerate(csv.reader(f, delimiter=delimiter))
                    if r and any(c.strip() for c in r) and not r[0].lstrip().startswith("#")
                ]
        except FileNotFoundError as e:
            raise FileFormatError(f"no such file: {p}") from e
        except (OSError, UnicodeDecodeError, csv.Error) as e:
            raise FileFormatError(f"cannot read {p} as CSV: {e}") from e
        if not rows:
            raise FileFormatError(f"{p} has no data rows")
        header = None
        try:
            [float(c) for c in rows[0][1]]
        except ValueError:
            header = [c.strip().lower() for c in rows[0][1]]
            rows = rows[1:]
        names = [c.strip().lower() for c in columns] if columns is not None else header
        width = len(rows[0][1]) if rows else len(names or ())
        if names is None:
            if width not in (2, 3):
                raise FileFormatError(
                    f"{p}: {width} columns and no header; add a header row naming them "
                    f"({', '.join(_CSV_COLUMNS)}) or pass columns="
                )
            names = ["x", "y", "z"][:width]
        unknown = [c for c in names if c not in _CSV_COLUMNS]
        if unknown:
            raise FileFormatError(
                f"{p}: unknown column {unknown[0]!r}; columns are named from: {', '.join(_CSV_COLUMNS)}"
            )
        if len(set(names)) != len(names):
            raise FileFormatError(f"{p}: a column name appears twice in {names}")
        if "x" not in names or "y" not in names:
            raise FileFormatError(f"{p}: columns x and y are required, got {names}")
        qn = [c for c in ("qw", "qx", "qy", "qz") if c in names]
        if qn and len(qn) != 4:
            raise FileFormatError(f"{p}: quaternion columns must be all of qw, qx, qy, qz, got {qn}")
        if not rows:
            raise FileFormatError(f"{p} has a header but no data rows")
        data = np.empty((len(rows), len(names)))
        for r, (line, cells) in enumerate(rows):
            if len(cells) != len(names):
                raise FileFormatError(
                    f"{p}, line {line}: {len(cells)} cells, expected {len(names)} ({', '.join(names)})"
                )
            for c, cell in enumerate(cells):
                try:
                    data[r, c] = float(cell)
                except ValueError:
                    data[r, c] = np.nan
                if not np.isfinite(data[r, c]):
                    raise FileFormatError(
                        f"{p}, line {line}, column {names[c]!r}: {cell.strip()!r} is not a finite number"
                    )
        col = {c: data[:, i] for i, c in enumerate(names)}
        points = np.column_stack([col[c] for c in ("x", "y", "z") if c in col])
        times = col.get("t")
        if times is not None and closed and period is None and len(points) > 1:
            scale = max(1.0, float(np.abs(points).max()))
            if np.abs(points[-1] - points[0]).max() > 1e-12 * scale:
                raise InvalidProblemError(
                    f"{p}: a closed path with a t column needs period, or a last row that repeats "
                    "the first point with the return time"
                )
        quats = np.column_stack([col[c] for c in ("qw", "qx", "qy", "qz")]) if qn else None
        return cls.from_waypoints(
            points,
            period,
            closed,
            times,
            quats,
            name=p.stem if name is None else name,
            speed_tolerance=speed_tolerance,
        )

    # -- orientation -----------------------------------------------------------------

    def _rotation_expression(self):
        """R(t) as a callable of an SX t: the normalized quaternion spline at the knot times."""
        q = self.quaternions.copy()
        for k in range(1, len(q)):  # sign-consistent along the path
            if q[k] @ q[k - 1] < 0:
                q[k] = -q[k]
        tk = np.asarray(self.knot_times)
        h = np.diff(tk)
        if self.closed:
            sign = 1.0 if q[-1] @ q[0] >= 0 else -1.0  # the loop closes on q or on -q
            coefs = _spline(h, np.vstack([q, sign * q[:1]]), True, sign)
        else:
            coefs = _spline(h, q, False)
        # guard: the spline of unit quaternions must stay away from 0 (else R(t) spins wildly)
        u = np.linspace(0, 1, 33)
        piece = np.repeat(np.arange(len(h)), u.size)
        norms = np.linalg.norm(_cubic(coefs[piece], np.tile(u, len(h)) * h[piece]), axis=1)
        if norms.min() < 0.1:
            k = int(piece[np.argmin(norms)])
            angle = np.degrees(2 * np.arccos(min(1.0, abs(q[k] @ q[(k + 1) % len(q)]))))
            raise InvalidProblemError(
                f"the orientation turns too fast between waypoints {k} and {(k + 1) % len(q)} "
                f"({angle:.0f} degrees): add waypoints in between"
            )
        self._qcoefs = coefs
        n, t0, T = len(h), float(tk[0]), self.duration
        rows = np.hstack([tk[:n, None], coefs.reshape(n, 16)])

        def rotation(t):
            tau = t - T * ca.floor((t - t0) / T) if self.closed else t
            sel = _select(tau, tk[:n], rows)
            return _quaternion_to_matrix(_horner(sel[1:], tau - sel[0], 3, 4))

        return rotation

    # -- diagnostics -----------------------------------------------------------------

    def check_grid(self, t0: float, tf: float, N: int, tolerance: float | None = None) -> list[str]:
        r"""Report where a grid of N control intervals on [t0, tf] is too coarse for this path.

        Two checks, each giving one message (an empty list means the grid resolves the path):

        * **Short segments:** a segment between two waypoints that lasts less than two control
          intervals h = (tf − t0)/N (the controls, constant per interval, cannot shape the
          motion inside it).
        * **Integration error of the path:** the model's RK4 step integrates ẋ over each
          interval by Simpson's rule, which is exact for a cubic but not across a knot (where
          x''' jumps) nor for the re-timed arc-length pieces. The sum over the intervals of
          |x(b) − x(a) − h/6 (ẋ(a) + 4ẋ(m) + ẋ(b))| estimates the end-effector drift from
          the path that this alone causes; it is reported when it exceeds ``tolerance``.

        Args:
            t0: Start time [s].
            tf: Final time [s], > t0.
            N: Number of control intervals, >= 1.
            tolerance: Largest accepted drift estimate [length units]; default 1e-5 × the path's
                length.

        Returns:
            Messages, each naming the problem, where it is and the N that would resolve it.

        Measured (PlanarArm [1, 0.8, 0.6], u = 0, max node tracking error |f(θ) − x|): for a
        4-waypoint loop timed by arc length the estimate is 1.5e-4 at N = 20, 9.8e-6 at N = 40
        against tracking errors of 1.3e-4 and 8.7e-6; for 24 noisy points on a circle,
        reported at N = 28 and 56, the tracking error (6.6e-4, 1.5e-4) is 20–70 times that of
        the circle itself on the same grid.
        """
        t0, tf = _checks.scalar("t0", t0), _checks.scalar("tf", tf)
        if tf <= t0:
            raise InvalidProblemError(f"tf must be > t0, got t0 = {t0}, tf = {tf}")
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
            raise InvalidProblemError(f"N must be an integer >= 1, got {N!r}")
        tol = 1e-5 * self.length if tolerance is None else _checks.scalar("tolerance", tolerance, minimum=0)
        h = (tf - t0) / N
        out = []
        tk = np.asarray(self.knot_times)
        K = len(tk) - 1
        short = []
        for k in range(K):
            a, b = tk[k], tk[k + 1]
            if self.closed:  # any repetition of the segment inside [t0, tf]
                shifts = np.arange(np.floor((t0 - b) / self.duration), np.ceil((tf - a) / self.duration) + 1)
                hit = np.any((a + shifts * self.duration < tf) & (b + shifts * self.duration > t0))
            else:
                hit = a < tf and b > t0
            if hit and b - a < 2 * h:
                short.append((b - a, k))
        if short:
            dt, k = min(short)
            j = (k + 1) % len(self.waypoints)
            need = int(np.ceil(2 * (tf - t0) / dt))
            out.append(
                f"{len(short)} path segment(s) last less than 2 control intervals (h = {h:.4g} s); "
                f"the shortest, waypoints {k} to {j}, lasts {dt:.4g} s: use N >= {need} or fewer waypoints"
            )
        ts = t0 + h * np.arange(N + 1)
        X, V = self.position(ts), self.velocity(ts)
        Vm = self.velocity(ts[:-1] + h / 2)
        e = np.linalg.norm(X[1:] - X[:-1] - h / 6 * (V[:-1] + 4 * Vm + V[1:]), axis=1)
        drift = float(e.sum())
        if drift > tol:
            i = int(np.argmax(e))
            need = int(np.ceil(N * (drift / tol) ** 0.25)) if tol > 0 else None
            hint = f"use N >= {need} (the estimate falls as h^4)" if need else "refine the grid"
            out.append(
                f"the path's integration error on this grid is {drift:.3g} (tolerance {tol:.3g}), "
                f"largest on the interval at t = {ts[i]:.4g} s: {hint}"
            )
        return out

    def __repr__(self) -> str:
        timing = "arc length" if self.speed is not None else "times"
        return (
            f"PathTask(name={self.name!r}, dim={self.dim}, waypoints={len(self.waypoints)}, "
            f"closed={self.closed}, duration={self.duration:.6g}, timing={timing!r})"
        )
