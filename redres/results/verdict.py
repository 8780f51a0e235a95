r"""Whether a motion is right: the verdict on a Solution.

A solver that converged has found a stationary point of *its* cost; with the paper's penalty
formulation that point may still cross a joint limit, push a link into an obstacle, exceed a
joint-rate limit, leave the task or fail to close the cycle. The :class:`Verdict` measures each
of these on the motion itself, in natural units, at the nodes **and between them**:

=====================  =============  ====================================================
check                  unit           measured value (0 when satisfied)
=====================  =============  ====================================================
``joint_limits``       rad            max(θᵢ − upperᵢ, lowerᵢ − θᵢ, 0)
<obstacle name>        length units   penetration depth max(R − d, 0), d the distance of a
                                      ball's robot point or link segment from its center (for
                                      the capsules: minus each pair's signed distance)
``velocity_limits``    rad/s          max(θ̇ᵢ − upperᵢ, lowerᵢ − θ̇ᵢ, 0), θ̇ = g(θ, u, t)
``acceleration_limits`` rad/s²        max(θ̈ᵢ − upperᵢ, lowerᵢ − θ̈ᵢ, 0) (with acceleration limits)
``tracking``           length units   ‖x_d(t) − f(θ)‖ (the position part of a pose task)
``orientation``        rad            angle of R_d Rᵀ (pose tasks only)
``axis``               rad            angle between the tool axis and d(t) (axis tasks only)
``waypoint_tracking``  length units   ‖x_d(t_w) − f(θ(t_w))‖ at each waypoint instant t_w
                                      (a path from waypoints only, see below)
``waypoint_orientation`` rad          the orientation (``waypoint_axis``: tool-axis) error
                                      there (a pose or axis task on waypoints)
``joint_step``         rad            maxᵢ |θᵢ(t_{w+1}) − θᵢ(t_w)|, the largest joint change
                                      between consecutive waypoints (not judged by default)
``periodicity``        rad            maxᵢ |θᵢ(t_f) − θᵢ(t₀)| (a periodic boundary only)
``rate_periodicity``   rad/s          maxᵢ |θ̇ᵢ(t_f) − θ̇ᵢ(t₀)|, the rate jump where the cycle
                                      restarts (``boundary="periodic"`` only)
=====================  =============  ====================================================

Between the nodes every interval is sampled by the model's one sampler
(:mod:`redres.model.symbolic.sampling`: integrated from its start node with its held control) at
:data:`~redres.model.SAMPLES_PER_INTERVAL` equally spaced instants; the final node is measured
too. An obstacle's value is its own :meth:`~redres.Obstacle.penetration` (length units), the
number :meth:`Solution.violations <redres.Solution.violations>` and the plots report under the
obstacle's name (the penalty acts on its residual, for the spheres the paper's R² − d²).

**A path from waypoints** (:meth:`PathTask.from_waypoints <redres.PathTask.from_waypoints>`,
:meth:`~redres.PathTask.from_csv`, or a pose or axis task on one) is also measured as the user
gave it: at every instant t_w at which the path is at a waypoint
(:meth:`PathTask.waypoint_instants <redres.PathTask.waypoint_instants>`, every cycle of a closed
one) the motion is sampled by the same sampler (integrated from the interval's start node with
its held control, not interpolated), its tracking and orientation errors are checked at the
``tracking`` and ``orientation`` (or ``axis``) tolerances (x_d(t_w) is the waypoint itself for a
spline, R_d(t_w) its given orientation), and the largest joint change between consecutive
waypoints is reported as ``joint_step`` (its tolerance is ``inf`` unless given, e.g.
``Tolerances(joint_step=math.radians(7))``). Each names the worst waypoint (its index and
instant) in :attr:`Check.detail`. A check
passes when its value is at most its tolerance (:class:`Tolerances`); ``Solution.success`` is
``converged`` **and** ``feasible``. Making a motion feasible is a driver's job
(:func:`redres.solve_feasible`, :mod:`redres.drivers.feasible`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import InvalidOptionError
from .measurement import Measurement, WaypointMeasures, measure

if TYPE_CHECKING:
    from ..model.problem import Problem

__all__ = [
    "Check",
    "Tolerances",
    "Verdict",
    "judge",
    "rank",
    "verdict_of",
    "worst_violation",
]

#: The unit of each kind of check.
UNITS = {
    "joint_limits": "rad",
    "velocity_limits": "rad/s",
    "obstacles": "length units",
    "tracking": "length units",
    "orientation": "rad",
    "axis": "rad",
    "periodicity": "rad",
    "rate_periodicity": "rad/s",
    "acceleration_limits": "rad/s²",
    "joint_step": "rad",
}


@dataclass(frozen=True)
class Tolerances:
    """The largest violation that each check of a :class:`Verdict` accepts.

    ``math.inf`` switches a check off (it is still measured and reported).

    Attributes:
        joint_limits: Joint angles beyond their limits [rad] (default 1e-3).
        velocity_limits: Joint rates beyond their limits [rad/s] (default 1e-3).
        obstacles: Penetration depth of a robot point or link into an obstacle [length units]
            (default 1e-3).
        tracking: End-effector position error ‖x_d(t) − f(θ)‖ [length units] (default 1e-3).
        orientation: End-effector orientation error of a pose task, the angle of R_d Rᵀ [rad]
            (default 1e-3).
        axis: Tool-axis error of an axis task, the angle between the tool axis and d(t) [rad]
            (default 1e-3).
        periodicity: maxᵢ |θᵢ(t_f) − θᵢ(t₀)| for a periodic boundary [rad] (default 1e-3).
        rate_periodicity: maxᵢ |θ̇ᵢ(t_f) − θ̇ᵢ(t₀)|, the joint-rate jump at the cycle's seam for
            ``boundary="periodic"`` [rad/s] (default 1e-3).
        acceleration_limits: Joint accelerations beyond their limits [rad/s²] (default 1e-3).
        joint_step: The largest joint change between consecutive waypoints of a path from
            waypoints [rad] (default ``inf``: measured and reported, not judged; a benchmark's
            "less than 7° between waypoints" is ``math.radians(7)``).

    The orientation tolerances are in radians like the checks: ``math.radians(0.1)`` for 0.1°
    (the report prints the degrees beside them). The tracking and orientation tolerances apply
    between the waypoints and at them alike.
    """

    joint_limits: float = 1e-3
    velocity_limits: float = 1e-3
    obstacles: float = 1e-3
    tracking: float = 1e-3
    orientation: float = 1e-3
    axis: float = 1e-3
    periodicity: float = 1e-3
    rate_periodicity: float = 1e-3
    acceleration_limits: float = 1e-3
    joint_step: float = math.inf

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            try:
                x = float(value)
            except (TypeError, ValueError):
                x = math.nan
            if isinstance(value, bool) or math.isnan(x) or x < 0:
                raise InvalidOptionError(
                    f"tolerance {f.name} must be a number >= 0 (math.inf switches the check off), "
                    f"got {value!r}"
                )
            object.__setattr__(self, f.name, x)

    @classmethod
    def of(cls, value: Tolerances | Mapping[str, float] | None) -> Tolerances:
        """``value`` as Tolerances: None gives the defaults, a dict overrides some of them.

        Raises:
            InvalidOptionError: Not a Tolerances, dict or None; an unknown name; a negative or
                NaN value.
        """
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            names = [f.name for f in fields(cls)]
            bad = [k for k in value if k not in names]
            if bad:
                raise InvalidOptionError(
                    f"unknown tolerance(s) {', '.join(map(repr, bad))}; choose from: {', '.join(names)}"
                )
            return cls(**value)
        raise InvalidOptionError(
            "tolerances must be a redres Tolerances, a dict of tolerances or None, "
            f"got {type(value).__name__}"
        )

    def as_dict(self) -> dict[str, float]:
        """The tolerances by name (JSON-able but for ``inf``)."""
        return asdict(self)


@dataclass(frozen=True)
class Check:
    """One check of a :class:`Verdict`.

    Attributes:
        name: ``joint_limits``, ``velocity_limits``, ``tracking``, ``orientation``, ``axis``,
            ``waypoint_tracking``, ``waypoint_orientation``, ``waypoint_axis``, ``joint_step``,
            ``periodicity``, ``rate_periodicity``, or an obstacle's name.
        kind: The :class:`Tolerances` field that applies (``obstacles`` for an obstacle).
        value: The largest violation over the nodes and the sample instants between them (for
            the waypoint checks: over the waypoint instants), in ``unit``; 0 when satisfied
            everywhere; inf if the motion is not finite there.
        tolerance: The largest value accepted.
        unit: ``rad``, ``rad/s`` or ``length units``.
        time: The first instant [s] at which the violation exceeds the tolerance, or None.
        worst_time: The instant [s] of the largest violation (None if it is 0).
        at_nodes: The largest violation at the nodes t_k only (for a waypoint check at the
            waypoint instants that are nodes; for ``joint_step`` the value itself).
        detail: What was worst, the joint by :attr:`redres.Robot.joint_names`: e.g.
            ``"arm_left_2_joint upper"`` (a URDF robot), ``"joint2 upper"``, ``"joint2 rate lower"``,
            ``"joint3"`` (periodicity), ``"point link2_end"``, ``"waypoint 17 at t = 0.7688 s"``
            or ``"panda_joint4 from waypoint 17 to 18 (t = 0.7688 to 0.8141 s)"``.
    """

    name: str
    kind: str
    value: float
    tolerance: float
    unit: str
    time: float | None = None
    worst_time: float | None = None
    at_nodes: float = 0.0
    detail: str = ""

    @property
    def passed(self) -> bool:
        """Whether ``value <= tolerance``."""
        return bool(self.value <= self.tolerance)

    def summary(self) -> dict[str, Any]:
        """A JSON-able dict of the check (``inf`` as a string)."""
        num = lambda x: x if x is None or math.isfinite(x) else str(x)
        return {
            "value": num(self.value),
            "tolerance": num(self.tolerance),
            "unit": self.unit,
            "passed": self.passed,
            "time": self.time,
            "worst_time": self.worst_time,
            "at_nodes": num(self.at_nodes),
            "detail": self.detail,
        }

    def __str__(self) -> str:
        rel = "<=" if self.passed else ">"
        rad = self.unit == "rad"  # the degrees beside the radians
        deg = lambda x: f" ({math.degrees(x):.3g}°)" if rad and math.isfinite(x) and x > 0 else ""
        s = f"{self.name} {self.value:.3g} {self.unit}{deg(self.value)} {rel} {self.tolerance:g}"
        s += deg(self.tolerance)
        if self.passed and self.detail:
            s += f" (worst: {self.detail})"
        if not self.passed:
            where = f"first at t = {self.time:.4g} s" if self.time is not None else ""
            if self.worst_time is not None and self.worst_time != self.time:
                where += f", worst at t = {self.worst_time:.4g} s"
            if self.at_nodes < 0.999 * self.value:
                where += f", {self.at_nodes:.3g} at the nodes"
            if self.detail:
                where += f"; {self.detail}"
            s += f" ({where.lstrip(', ')})"
        return s


@dataclass(frozen=True)
class Verdict:
    """Whether a motion meets its limits, obstacles, task and cycle within tolerances.

    ``str(verdict)`` is a readable report: each failed check with its value, tolerance, unit and
    the first time it failed, then the checks that passed.

    Attributes:
        checks: Every check, in a fixed order (joint limits, obstacles, rates, tracking,
            orientation or axis, the waypoint checks, periodicity, rate periodicity; those that
            apply to the problem).
    """

    checks: tuple[Check, ...]

    @property
    def feasible(self) -> bool:
        """Whether every check passed."""
        return all(c.passed for c in self.checks)

    @property
    def failed(self) -> list[Check]:
        """The checks that did not pass."""
        return [c for c in self.checks if not c.passed]

    @property
    def names(self) -> tuple[str, ...]:
        """The names of the checks."""
        return tuple(c.name for c in self.checks)

    def __getitem__(self, name: str) -> Check:
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(f"no check {name!r}; the checks are: {', '.join(self.names)}")

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def values(self) -> dict[str, float]:
        """``{check name: value}``."""
        return {c.name: c.value for c in self.checks}

    def violations(self) -> dict[str, float]:
        """The values of the constraint checks only: ``joint_limits`` [rad], each obstacle's
        penetration [length units], ``velocity_limits`` [rad/s] (0 where satisfied)."""
        kinds = ("joint_limits", "obstacles", "velocity_limits")
        return {c.name: c.value for c in self.checks if c.kind in kinds}

    def summary(self) -> dict[str, Any]:
        """A JSON-able dict: ``feasible``, ``failed`` (names) and each check's :meth:`Check.summary`."""
        return {
            "feasible": self.feasible,
            "failed": [c.name for c in self.failed],
            "checks": {c.name: c.summary() for c in self.checks},
        }

    def __str__(self) -> str:
        bad = self.failed
        if not bad:
            lines = [f"feasible: all {len(self.checks)} checks within tolerance"]
        else:
            lines = [f"infeasible: {len(bad)} of {len(self.checks)} checks failed"]
            lines += [f"  FAILED {c}" for c in bad]
        lines += [f"  passed {c}" for c in self.checks if c.passed]
        return "\n".join(lines)

    def __repr__(self) -> str:
        failed = ", ".join(c.name for c in self.failed) or "none"
        return f"Verdict(feasible={self.feasible}, failed=[{failed}])"


# -- measuring -------------------------------------------------------------------------------
def _excess(x: np.ndarray, bounds) -> tuple[np.ndarray, np.ndarray]:
    """Per-instant largest excess over (lower, upper) bounds of rows x (n, K), and its row code.

    The code is ``i`` for row i's upper bound, ``n + i`` for its lower bound.
    """
    lo, hi = bounds
    with np.errstate(invalid="ignore"):
        ex = np.vstack([x - hi[:, None], lo[:, None] - x])  # (2n, K)
    ex = np.where(np.isnan(ex), np.inf, ex)
    return ex.max(axis=0), ex.argmax(axis=0)


def _check(name, kind, series, ts, node, tol, unit, detail_of=None) -> Check:
    """A Check from a violation series (K,) (negative = clear)."""
    s = np.where(np.isnan(series), np.inf, np.asarray(series, float))
    value = float(max(0.0, s.max())) if s.size else 0.0
    k_worst = int(np.argmax(s)) if s.size else 0
    over = np.flatnonzero(s > tol)
    return Check(
        name=name,
        kind=kind,
        value=value,
        tolerance=float(tol),
        unit=unit,
        time=float(ts[over[0]]) if over.size else None,
        worst_time=float(ts[k_worst]) if value > 0 else None,
        at_nodes=float(max(0.0, s[node].max())) if s.size else 0.0,
        detail=detail_of(k_worst) if (detail_of is not None and value > 0) else "",
    )


def verdict_of(problem: Problem, m: Measurement, tolerances: Tolerances) -> Verdict:
    """The verdict of measures ``m`` (:func:`measure`) at ``tolerances`` (:func:`judge`, measured)."""
    tol, checks = tolerances, []
    n, ts, node = problem.n, m.t, m.node
    names = problem.robot.joint_names
    side = lambda code: f"{names[code % n]} {'upper' if code < n else 'lower'}"
    if problem.joint_limits is not None:
        ex, code = _excess(m.joint, problem.joint_limits)
        checks.append(
            _check(
                "joint_limits", "joint_limits", ex, ts, node, tol.joint_limits, "rad", lambda k: side(code[k])
            )
        )
    row = 0
    for ob, pairs in zip(problem.obstacles, problem.obstacle_pairs, strict=True):
        rows = m.depth[row : row + len(pairs)]  # (pairs, K): the deepest pair at each instant
        worst = rows.argmax(axis=0)
        where = lambda k, w=worst, p=pairs: p[w[k]]
        depth = rows.max(axis=0)
        checks.append(_check(ob.name, "obstacles", depth, ts, node, tol.obstacles, UNITS["obstacles"], where))
        row += len(pairs)
    if problem.velocity_limits is not None:
        ex, code = _excess(m.rate, problem.velocity_limits)
        rate = lambda code_: f"{names[code_ % n]} rate {'upper' if code_ < n else 'lower'}"
        checks.append(
            _check(
                "velocity_limits",
                "velocity_limits",
                ex,
                ts,
                node,
                tol.velocity_limits,
                "rad/s",
                lambda k: rate(code[k]),
            )
        )
    if problem.acceleration_limits is not None and m.acceleration is not None:
        ex, code = _excess(m.acceleration, problem.acceleration_limits)
        acc = lambda k, c=code: f"{names[c[k] % n]} acceleration {'upper' if c[k] < n else 'lower'}"
        lim = tol.acceleration_limits
        checks.append(_check("acceleration_limits", "acceleration_limits", ex, ts, node, lim, "rad/s²", acc))
    checks.append(_check("tracking", "tracking", m.position, ts, node, tol.tracking, "length units"))
    if m.orientation is not None:
        kind = "axis" if problem.task.has_axis else "orientation"
        checks.append(_check(kind, kind, m.orientation, ts, node, getattr(tol, kind), "rad"))
    if m.waypoints is not None:
        checks += _waypoint_checks(problem, m.waypoints, tol)
    for name, jump in (("periodicity", m.periodicity), ("rate_periodicity", m.rate_jump)):
        if jump is not None:
            checks.append(_seam_check(name, jump, float(ts[-1]), getattr(tol, name), names))
    return Verdict(tuple(checks))


def _waypoint_checks(problem: Problem, w: WaypointMeasures, tol: Tolerances) -> list[Check]:
    """The checks at the waypoint instants: tracking, orientation (or axis), the joint step."""
    at = lambda k: f"waypoint {w.waypoint[k]} at t = {w.t[k]:.4g} s"
    checks = [
        _check("waypoint_tracking", "tracking", w.position, w.t, w.node, tol.tracking, UNITS["tracking"], at)
    ]
    if w.orientation is not None:
        kind = "axis" if problem.task.has_axis else "orientation"
        name = f"waypoint_{kind}"
        checks.append(_check(name, kind, w.orientation, w.t, w.node, getattr(tol, kind), "rad", at))
    if w.t.size >= 2:
        with np.errstate(invalid="ignore"):
            steps = np.abs(np.diff(w.joint, axis=1))  # (n, W − 1)
        steps = np.where(np.isnan(steps), np.inf, steps)
        joint = steps.argmax(axis=0)
        names = problem.robot.joint_names
        step = lambda k: (
            f"{names[joint[k]]} from waypoint {w.waypoint[k]} to {w.waypoint[k + 1]} "
            f"(t = {w.t[k]:.4g} to {w.t[k + 1]:.4g} s)"
        )
        series, every = steps.max(axis=0), np.ones(w.t.size - 1, bool)
        checks.append(
            _check("joint_step", "joint_step", series, w.t[:-1], every, tol.joint_step, "rad", step)
        )
    return checks


def _seam_check(name: str, jump: np.ndarray, tf: float, tolerance: float, joints) -> Check:
    """The check of a jump (n,) where the cycle restarts, at t_f (``joints``: the joints' names)."""
    p = np.where(np.isnan(jump), np.inf, jump)
    value, i = float(p.max()), int(p.argmax())
    return Check(
        name=name,
        kind=name,
        value=value,
        tolerance=tolerance,
        unit=UNITS[name],
        time=tf if value > tolerance else None,
        worst_time=tf if value > 0 else None,
        at_nodes=value,
        detail=joints[i] if value > 0 else "",
    )


def worst_violation(verdict: Verdict) -> float:
    """The largest ``value / tolerance`` over the checks (0 when all are 0; checks switched off
    by an infinite tolerance are left out; inf for a motion that is not finite)."""
    ratios = [c.value / c.tolerance if c.tolerance > 0 else (math.inf if c.value > 0 else 0.0)
              for c in verdict.checks if math.isfinite(c.tolerance)]  # fmt: skip
    return max(ratios, default=0.0)


#: Infeasible motions whose worst violations differ by less than this ratio rank as equally
#: violating, and the one with fewer failed checks first.
RANK_RATIO = 1.01


def rank(verdict: Verdict, cost: float) -> tuple[bool, float, int, float]:
    """The sort key of a motion: feasible before infeasible; then Q* (feasible) or, for an
    infeasible motion, the smallest worst violation (:func:`worst_violation`, in steps of
    :data:`RANK_RATIO`), then the fewest failed checks, then the worst violation itself."""
    if verdict.feasible:
        return (False, float(cost), 0, 0.0)
    worst = worst_violation(verdict)
    step = math.floor(math.log(worst) / math.log(RANK_RATIO)) if 0 < worst < math.inf else worst
    return (True, float(step), len(verdict.failed), worst)


def judge(problem: Problem, theta, v, tolerances: Tolerances | Mapping[str, float] | None = None) -> Verdict:
    """The verdict on a motion of ``problem`` (what :attr:`Solution.verdict` computes).

    Args:
        problem: The problem.
        theta: Node states θ(t_k) [rad], shape (N+1, n).
        v: Node controls in null-space coordinates, shape (N+1, n − m).
        tolerances: :class:`Tolerances`, a dict overriding some defaults, or None (defaults).

    Returns:
        The :class:`Verdict`.
    """
    return verdict_of(problem, measure(problem, theta, v), Tolerances.of(tolerances))
