r"""Paths from data: splines through waypoints, or straight edges with blended corners, as tasks.

A :class:`PathTask` is a :class:`~redres.Task` whose x(t) is piecewise polynomial through given
waypoints p₀ … p_{K−1} (closed or open, 2-D or 3-D), written as one CasADi ``SX`` expression of
t (each piece's constant coefficients selected by the time, see
:func:`redres.model.tasks.splines.select`), so the model differentiates it exactly: ẋ(t) is the
path's own derivative, not a finite difference.

**Geometry** (``corners``).

* ``"spline"`` (the default): a C² cubic spline in the chordal parameter s (knot spacing
  hₖ = |pₖ₊₁ − pₖ|), periodic (C² across every knot, the last point joined back to the first)
  for a closed path, natural (x'' = 0 at both ends) for an open one. It passes through every
  waypoint and rounds every corner: 8 waypoints on a rectangle give an oval.
* ``"blend"``: the straight edges between the waypoints, each corner replaced by a C² quintic
  blend inside the ball of radius ``blend_radius`` about it (:mod:`redres.model.tasks.corners`).
  Outside the blends the path is the polyline itself; x(t), ẋ(t) and ẍ(t) are continuous
  everywhere (the curvature is 0 where a blend meets an edge), only the jerk jumps there. The
  model integrates ẋ(t), which stays C¹, so its RK4 step (Simpson's rule on ẋ) keeps its order
  inside each piece and loses it only on the intervals holding a blend's ends (see
  :meth:`PathTask.check_grid`). A waypoint's time is the middle of its blend (the path passes
  0.155 r from a right-angle corner); a closed path starts there at waypoint 0.

The solve of a spline's second derivatives is tridiagonal (cyclic for a closed path) and takes
O(K) time and memory (:func:`redres.model.tasks.splines.cubic_spline`).

**Timing.**

* By arc length (the default, and the only one for blended corners): x(t) = p(σ(t)) on each
  piece, with σ(t) the inverse of the piece's arc-length function, so the speed |ẋ| is the
  constant v = L / T. σ(t) is a quintic Hermite interpolant of the exact inverse (values, first
  and second derivatives matched at sub-knots, so x(t) stays C²); each piece is split until the
  speed deviates from v by at most ``speed_tolerance`` (relative, default 1e-6; the
  sub-intervals are refined until 12 samples inside each are within half of it).
* By given times t₀ < t₁ < … (splines only): the spline is built directly in t with these knots
  (piecewise cubic in t), and the speed is whatever the data imply.

A closed path wraps t modulo its period T (τ = t − T⌊(t − t₀)/T⌋), so it is valid for any
number of cycles; an open path extends its end polynomials outside [t₀, t₀ + duration].

**Orientations** (optional, for 3-D paths) are interpolated on SO(3) by a C² cubic spline of
sign-consistent unit quaternions (periodic, or antiperiodic when the loop's quaternions close
with the opposite sign) at the waypoints' times, normalized and turned into R(t); the result is
a :class:`~redres.PoseTask`. R(t) is orthonormal to rounding for every t.

**Size and cost.** An evaluation of x(t) or ẋ(t) finds its piece by binary search, so its cost
does not grow with the number of pieces; building the path and a model on it grows linearly
with K (the measurements are in the README, *Measured choices*). At most
:data:`~redres.model.tasks.waypoints.MAX_WAYPOINTS` waypoints are taken. Detail finer than the
control grid is lost on it anyway (see :meth:`PathTask.check_grid`): thin dense data out first.
"""

from __future__ import annotations

import os
from collections.abc import Sequence

import casadi as ca
import numpy as np

from ... import _checks
from ...exceptions import InvalidProblemError
from .corners import blended_polyline
from .rotations import quaternion_to_matrix
from .splines import cubic_spline, horner, lengths, sampled_norms, select, time_maps
from .task import PoseTask, Task
from .waypoints import check_size, checked_waypoints, read_columns

__all__ = ["MAX_GRID", "PathTask", "waypoint_path"]

_CORNERS = ("spline", "blend")
#: The largest N that :meth:`PathTask.grid_size` returns (a finer grid is beyond any direct solve).
MAX_GRID = 20_000
# -- the task -------------------------------------------------------------------------


class PathTask(Task):
    r"""A path through waypoints: a C² cubic spline or straight edges with C² corner blends, timed
    by arc length (or, for a spline, by given times).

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
        corners: ``"spline"`` (a C² spline through every waypoint) or ``"blend"`` (straight
            edges joined by C² blends; timed by arc length, so ``times`` must be None).
        blend_radius: For ``corners="blend"``: r > 0 [length units], the radius of the ball
            about each corner inside which the path leaves the edges; at most half of every
            edge between two blended corners (all of an open path's first or last edge).

    Attributes:
        waypoints: The waypoints, shape (K, dim) (without a dropped duplicate), read-only.
        closed: Whether the path is a loop.
        corners: ``"spline"`` or ``"blend"``.
        knot_times: The time of each waypoint [s] (with blended corners, of the middle of its
            blend); for a closed path one more entry, the return time t₀ + T. Read-only.
        duration: Time of one loop (closed) or of the whole path (open) [s].
        length: Arc length of the path (one loop) [length units], by Gauss–Legendre.
        speed: The constant speed L / duration [length units/s] under arc-length timing; None
            when times are given.
        pieces: Number of polynomial pieces in x(t) (the time-map sub-intervals of every
            segment, edge and half blend).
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
        corners: str = "spline",
        blend_radius: float | None = None,
        _orientations=None,
    ):
        self.closed = bool(closed)
        self.corners = _checks.choice("corners", corners, _CORNERS)
        P, T, tk, quats = checked_waypoints(points, period, self.closed, times, _orientations)
        if self.corners == "blend" and tk is not None:
            raise InvalidProblemError("corners='blend' is timed by arc length: give period, not times")
        if self.corners == "spline" and blend_radius is not None:
            raise InvalidProblemError(
                "blend_radius is for corners='blend' (the default corners='spline' has none)"
            )
        self.waypoints = _checks.frozen(P)
        self.quaternions = None if quats is None else _checks.frozen(quats)
        tol = _checks.scalar("speed_tolerance", speed_tolerance, minimum=0, strict=True)
        K = P.shape[0]
        Y = np.vstack([P, P[:1]]) if self.closed else P
        if tk is not None:  # a spline in t through the waypoints at their times
            coefs = cubic_spline(np.diff(tk), Y, self.closed)
            self.length = float(lengths(coefs, np.diff(tk)).sum())
            self.speed = None
            self._map = None
            starts = tk
        else:  # a curve in a parameter σ, re-timed to constant speed
            if self.corners == "blend":
                coefs, h, marks, labels = blended_polyline(P, self.closed, blend_radius)
                where = labels.__getitem__
            else:  # the chordal spline
                h = np.linalg.norm(np.diff(Y, axis=0), axis=1)
                coefs, marks = cubic_spline(h, Y, self.closed), np.arange(len(Y))

                def where(k):
                    return f"between waypoints {k} and {(k + 1) % K}"

            seg_len = lengths(coefs, h)
            self.length = float(seg_len.sum())
            self.speed = self.length / T
            starts = np.concatenate([[0.0], np.cumsum(seg_len) / self.speed])
            starts[-1] = T  # exact, so the loop closes at the period
            piece, local, q = time_maps(coefs, h, np.diff(starts), self.speed, tol, where)
            self._map = (starts[piece] + local, q)
            tk = starts[marks]
        self._coefs = coefs  # (pieces, degree + 1, d), in σ (arc-length timing) or in t − tₖ
        self._starts = starts[:-1]  # the start time of each piece
        self.knot_times = _checks.frozen(np.asarray(tk, dtype=float))
        self.duration = float(tk[-1] - tk[0])
        self.pieces = len(coefs) if self._map is None else len(self._map[0])
        t0 = float(tk[0])

        def position(t):
            tau = t - self.duration * ca.floor((t - t0) / self.duration) if self.closed else t
            return self._expression(tau)

        super().__init__(position, period=self.duration if self.closed else None, name=name)

    # -- construction ----------------------------------------------------------------

    def _expression(self, tau: ca.SX) -> ca.SX:
        """x(τ) for τ already wrapped into one period (closed paths)."""
        n, k, d = self._coefs.shape
        tk = self._starts
        seg = select(tau, tk, np.hstack([tk[:, None], self._coefs.reshape(n, k * d)]))
        if self._map is None:
            sigma = tau - seg[0]
        else:
            starts, q = self._map
            tm = select(tau, starts, np.hstack([starts[:, None], q]))
            sigma = horner(tm[1:], tau - tm[0], 5)
        return horner(seg[1:], sigma, k - 1, d)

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
        *,
        corners: str = "spline",
        blend_radius: float | None = None,
    ) -> PathTask | PoseTask:
        r"""A path through waypoints, with optional orientations.

        Args:
            points, period, closed, times, name, speed_tolerance, corners, blend_radius: As for
                :class:`PathTask`.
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
            InvalidProblemError: Wrong shapes, NaN, more than
                :data:`~redres.model.tasks.waypoints.MAX_WAYPOINTS`, equal consecutive
                waypoints, too few waypoints, times not increasing or disagreeing with period,
                orientations that are not rotations or that turn too fast between
                two waypoints (the quaternion spline would pass near zero), an unknown
                ``corners``, a missing or too large ``blend_radius``, a path that (nearly)
                stops and cannot be timed by arc length.
        """
        path = cls(
            points,
            period,
            closed,
            times,
            name,
            speed_tolerance,
            corners=corners,
            blend_radius=blend_radius,
            _orientations=orientations,
        )
        if path.quaternions is None:
            return path
        return PoseTask(path, path._rotation_expression(path.quaternions), name=name)

    @classmethod
    def from_csv(
        cls,
        path: str | os.PathLike,
        period: float | None = None,
        closed: bool = True,
        columns: Sequence[str] | None = None,
        delimiter: str | None = None,
        name: str | None = None,
        speed_tolerance: float = 1e-6,
        *,
        corners: str = "spline",
        blend_radius: float | None = None,
    ) -> PathTask | PoseTask:
        """A path from a file of waypoints, one per row (CSV, or separated by semicolons, tabs or
        spaces).

        Columns are named by a header row or by ``columns``: ``x``, ``y`` (required), ``z``
        (a 3-D path), ``t`` (the waypoint times [s]; else arc-length timing) and ``qw``,
        ``qx``, ``qy``, ``qz`` (all four or none: orientations, giving a PoseTask). Without a
        header and without ``columns``, 2 columns are x, y and 3 are x, y, z. Blank lines and
        lines starting with ``#`` are skipped, a UTF-8 byte-order mark and empty cells at the end
        of a line are dropped (see :mod:`redres.model.tasks.waypoints`). For a closed path with a ``t``
        column, a last row that repeats the first point carries the return time; else ``period``
        gives it.

        Args:
            path: The file.
            period: As for :meth:`from_waypoints` (not needed when the times fix it).
            closed: A closed loop or an open path.
            columns: The names of the file's columns, in order (for a file without a header,
                or to override it).
            delimiter: The cell separator: None (detected: tabs, semicolons, commas, else runs
                of spaces), ``"whitespace"`` or one character.
            name: A label (default: the file's stem).
            speed_tolerance, corners, blend_radius: As for :meth:`from_waypoints`.

        Raises:
            FileFormatError: A missing file, an unknown or repeated column name, a row with the
                wrong number of cells, a cell that is not a finite number, no data rows.
            InvalidProblemError: More rows than
                :data:`~redres.model.tasks.waypoints.MAX_WAYPOINTS` (before they are parsed), a
                bad delimiter, data that :meth:`from_waypoints` refuses.
        """
        p, col = read_columns(path, columns, delimiter, check_rows=check_size)
        points = np.column_stack([col[c] for c in ("x", "y", "z") if c in col])
        times = col.get("t")
        if times is not None and closed and period is None and len(points) > 1:
            scale = max(1.0, float(np.abs(points).max()))
            if np.abs(points[-1] - points[0]).max() > 1e-12 * scale:
                raise InvalidProblemError(
                    f"{p}: a closed path with a t column needs period, or a last row that repeats "
                    "the first point with the return time"
                )
        quats = np.column_stack([col[c] for c in ("qw", "qx", "qy", "qz")]) if "qw" in col else None
        return cls.from_waypoints(
            points,
            period,
            closed,
            times,
            quats,
            name=p.stem if name is None else name,
            speed_tolerance=speed_tolerance,
            corners=corners,
            blend_radius=blend_radius,
        )

    # -- orientation -----------------------------------------------------------------

    def _rotation_expression(self, quaternions: np.ndarray):
        """R(t) as a callable of an SX t: the normalized spline of ``quaternions`` (the path's, at the
        knot times)."""
        q = quaternions.copy()
        dots = np.einsum("ij,ij->i", q[1:], q[:-1])
        q[1:] *= np.cumprod(np.where(dots < 0, -1.0, 1.0))[:, None]  # sign-consistent along the path
        tk = np.asarray(self.knot_times)
        h = np.diff(tk)
        if self.closed:
            sign = 1.0 if q[-1] @ q[0] >= 0 else -1.0  # the loop closes on q or on -q
            coefs = cubic_spline(h, np.vstack([q, sign * q[:1]]), True, sign)
        else:
            coefs = cubic_spline(h, q, False)
        # guard: the spline of unit quaternions must stay away from 0 (else R(t) spins wildly)
        norms, _ = sampled_norms(coefs, h, 33)
        if norms.min() < 0.1:
            k = int(np.argmin(norms))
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
            sel = select(tau, tk[:n], rows)
            return quaternion_to_matrix(horner(sel[1:], tau - sel[0], 3, 4))

        return rotation

    # -- diagnostics -----------------------------------------------------------------

    def check_grid(
        self, t0: float, tf: float, N: int, tolerance: float | None = None, *, segments: bool = True
    ) -> list[str]:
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
          With blended corners the jerk jumps where each blend meets an edge and the estimate
          falls only as h³: each blend needs several intervals.

        Args:
            t0: Start time [s].
            tf: Final time [s], > t0.
            N: Number of control intervals, >= 1.
            tolerance: Largest accepted drift estimate [length units]; default 1e-5 × the path's
                length.

        Returns:
            Messages, each naming the problem, where it is and the N that would resolve it. The
            drift estimate follows the tracking error it predicts (README, *Measured choices*).
            :meth:`grid_size` finds the least N with none.
        """
        return self._grid_report(t0, tf, N, tolerance, segments)[0]

    def grid_size(
        self, t0: float, tf: float, tolerance: float | None = None, minimum: int = 1, *, segments: bool = True
    ) -> int:
        r"""The least N >= ``minimum`` (to within 5 %) whose grid :meth:`check_grid` accepts.

        It follows from the path: the durations of its segments (the waypoints' spacing over the
        speed; two intervals in the shortest), its corners and its speed (the drift estimate).
        The estimate is not always in its asymptotic range (a spline through a polyline's corners
        falls slower than h⁴ at first), so N grows from the advised value until the grid passes,
        then is bisected down to within 5 % of the least passing N.

        Args:
            t0: Start time [s].
            tf: Final time [s], > t0.
            tolerance: As for :meth:`check_grid` [length units].
            minimum: The least N returned, >= 1.
            segments: As for :meth:`check_grid`.

        Returns:
            N, at most :data:`MAX_GRID` (which is returned when even it is too coarse).
        """
        N = _checks.integer("minimum", minimum, 1)
        lo = N - 1  # the largest N known to fail (or not to be taken)
        while True:
            msgs, need = self._grid_report(t0, tf, N, tolerance, segments)
            if not msgs:
                break
            if N >= MAX_GRID:
                return MAX_GRID
            lo, N = N, min(MAX_GRID, max(need, int(np.ceil(1.25 * N))))
        while N - lo > max(1, N // 20):  # bisect: lo fails, N passes
            mid = (lo + N) // 2
            lo, N = (mid, N) if self._grid_report(t0, tf, mid, tolerance, segments)[0] else (lo, mid)
        return N

    def _grid_report(self, t0, tf, N, tolerance, segments: bool = True) -> tuple[list[str], int]:
        """:meth:`check_grid`'s messages, and the largest N they advise (N itself without any)."""
        t0, tf = _checks.scalar("t0", t0), _checks.scalar("tf", tf)
        if tf <= t0:
            raise InvalidProblemError(f"tf must be > t0, got t0 = {t0}, tf = {tf}")
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
            raise InvalidProblemError(f"N must be an integer >= 1, got {N!r}")
        tol = 1e-5 * self.length if tolerance is None else _checks.scalar("tolerance", tolerance, minimum=0)
        h = (tf - t0) / N
        out, needed = [], int(N)
        tk = np.asarray(self.knot_times)
        a, b = tk[:-1], tk[1:]
        if self.closed:  # any repetition a + sD, b + sD of a segment inside [t0, tf]
            D = self.duration
            s = np.floor((t0 - b) / D)
            for _ in range(2):  # the least shift with b + sD > t0 (rounding: at most 2 above)
                s = np.where(b + s * D > t0, s, s + 1)
            hit = a + s * D < tf
        else:
            hit = (a < tf) & (b > t0)
        short = np.flatnonzero(hit & (b - a < 2 * h)) if segments else np.zeros(0, int)
        if short.size:
            k = int(short[np.argmin((b - a)[short])])
            dt, j = b[k] - a[k], (k + 1) % len(self.waypoints)
            need = int(np.ceil(2 * (tf - t0) / dt))
            needed = max(needed, need)
            out.append(
                f"{short.size} path segment(s) last less than 2 control intervals (h = {h:.4g} s); "
                f"the shortest, waypoints {k} to {j}, lasts {dt:.4g} s: use N >= {need} or fewer waypoints"
            )
        ts = t0 + h * np.arange(N + 1)
        X, V = self.position(ts), self.velocity(ts)
        Vm = self.velocity(ts[:-1] + h / 2)
        e = np.linalg.norm(X[1:] - X[:-1] - h / 6 * (V[:-1] + 4 * Vm + V[1:]), axis=1)
        drift = float(e.sum())
        if drift > tol:
            i = int(np.argmax(e))
            order = 3 if self.corners == "blend" else 4  # blends: jerk jumps of order v³κ/r
            finer = int(np.ceil(N * (drift / tol) ** (1 / order))) if tol > 0 else None
            needed = max(needed, finer or 2 * N)
            hint = f"use N >= {finer} (the estimate falls as h^{order})" if finer else "refine the grid"
            out.append(
                f"the path's integration error on this grid is {drift:.3g} (tolerance {tol:.3g}), "
                f"largest on the interval at t = {ts[i]:.4g} s: {hint}"
            )
        return out, needed

    def waypoint_instants(self, t0: float, tf: float) -> tuple[np.ndarray, np.ndarray]:
        """The instants in [t0, tf] at which the path is at a waypoint, in time order.

        A closed path is at waypoint k at ``knot_times[k]`` + s·duration for every whole s (each
        cycle inside [t0, tf]); an open one at ``knot_times[k]`` once. With blended corners the
        instant is the middle of the corner's blend (the path passes inside the corner there).
        Instants within 1e-9·(tf − t0) of t0 or tf count as t0 or tf.

        Args:
            t0: Start time [s].
            tf: Final time [s], > t0.

        Returns:
            ``(index, t)``: the waypoint of each instant (0-based, a row of :attr:`waypoints`),
            shape (W,) int, and the instants [s], shape (W,), increasing.
        """
        t0, tf = _checks.scalar("t0", t0), _checks.scalar("tf", tf)
        if tf <= t0:
            raise InvalidProblemError(f"tf must be > t0, got t0 = {t0}, tf = {tf}")
        tk = np.asarray(self.knot_times)[: len(self.waypoints)]
        index = np.arange(len(self.waypoints))
        if self.closed:
            D = self.duration
            shifts = np.arange(np.floor((t0 - tk.max()) / D), np.ceil((tf - tk.min()) / D) + 1)
            t = (tk[None, :] + D * shifts[:, None]).ravel()
            index = np.tile(index, shifts.size)
        else:
            t = tk
        snap = 1e-9 * (tf - t0)
        keep = (t >= t0 - snap) & (t <= tf + snap)
        t, index = np.clip(t[keep], t0, tf), index[keep]
        order = np.argsort(t, kind="stable")
        return index[order], t[order]

    def __repr__(self) -> str:
        timing = "arc length" if self.speed is not None else "times"
        corners = ", corners='blend'" if self.corners == "blend" else ""
        return (
            f"PathTask(name={self.name!r}, dim={self.dim}, waypoints={len(self.waypoints)}, "
            f"closed={self.closed}, duration={self.duration:.6g}, timing={timing!r}{corners})"
        )


def waypoint_path(task: Task) -> PathTask | None:
    """The :class:`PathTask` that ``task`` is made from: the task itself, or the ``translation`` of
    a :class:`~redres.PoseTask` or :class:`~redres.AxisTask` on one (what
    :meth:`PathTask.from_waypoints` and :meth:`PathTask.from_csv` return with orientations); else
    None."""
    if isinstance(task, PathTask):
        return task
    inner = getattr(task, "translation", None)
    return inner if isinstance(inner, PathTask) else None
