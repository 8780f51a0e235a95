r"""Whether a motion is right: the verdict on a Solution, and constraints held by continuation.

A solver that converged has found a stationary point of *its* cost; with the paper's penalty
formulation that point may still cross a joint limit, push a link into an obstacle, exceed a
joint-rate limit, leave the task or fail to close the cycle. The :class:`Verdict` measures each
of these on the motion itself, in natural units, at the nodes **and between them**:

=====================  =============  ====================================================
check                  unit           measured value (0 when satisfied)
=====================  =============  ====================================================
``joint_limits``       rad            max(θᵢ − upperᵢ, lowerᵢ − θᵢ, 0)
<obstacle name>        length units   penetration depth max(R − d, 0), d the distance of the
                                      robot point (SphereObstacle) or link segment
                                      (SegmentObstacle) from the center
``velocity_limits``    rad/s          max(θ̇ᵢ − upperᵢ, lowerᵢ − θ̇ᵢ, 0), θ̇ = g(θ, u, t)
``tracking``           length units   ‖x_d(t) − f(θ)‖ (the position part of a pose task)
``orientation``        rad            angle of R_d Rᵀ (pose tasks only)
``periodicity``        rad            maxᵢ |θᵢ(t_f) − θᵢ(t₀)| (periodic boundary only)
=====================  =============  ====================================================

Between the nodes every interval is integrated from its start node with its first-order-hold
control (the model's RK4 with ``substeps`` steps per sample step) and measured at
:data:`~redres.model.SAMPLES_PER_INTERVAL` equally spaced instants, the same instants as
:meth:`redres.Model.violations`; the final node is measured too. A check passes when its value
is at most its tolerance (:class:`Tolerances`); ``Solution.success`` is ``converged`` **and**
``feasible``.

:func:`solve_feasible` keeps the paper's penalty formulation and raises the weights of the
violated groups (φ, K_t, and K_f for the cycle) by warm-started continuation, the exterior
penalty method, until the verdict holds, the violations stop falling (no motion meets the
limits: the verdict then says which and by how much) or a round limit is reached.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import casadi as ca
import numpy as np

from . import _checks
from .exceptions import InvalidOptionError
from .kinematics import vee
from .model import SAMPLES_PER_INTERVAL, _rk4
from .obstacles import SegmentObstacle, SphereObstacle

if TYPE_CHECKING:
    from .problem import Problem
    from .solution import Solution

__all__ = [
    "Check",
    "Measurement",
    "Tolerances",
    "Verdict",
    "judge",
    "measure",
    "solve_feasible",
    "verdict_of",
]

#: The unit of each kind of check.
UNITS = {
    "joint_limits": "rad",
    "velocity_limits": "rad/s",
    "obstacles": "length units",
    "tracking": "length units",
    "orientation": "rad",
    "periodicity": "rad",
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
        periodicity: maxᵢ |θᵢ(t_f) − θᵢ(t₀)| for the periodic boundary [rad] (default 1e-3).
    """

    joint_limits: float = 1e-3
    velocity_limits: float = 1e-3
    obstacles: float = 1e-3
    tracking: float = 1e-3
    orientation: float = 1e-3
    periodicity: float = 1e-3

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
        name: ``joint_limits``, ``velocity_limits``, ``tracking``, ``orientation``,
            ``periodicity``, or an obstacle's name.
        kind: The :class:`Tolerances` field that applies (``obstacles`` for an obstacle).
        value: The largest violation over the nodes and the sample instants between them, in
            ``unit``; 0 when satisfied everywhere; inf if the motion is not finite there.
        tolerance: The largest value accepted.
        unit: ``rad``, ``rad/s`` or ``length units``.
        time: The first instant [s] at which the violation exceeds the tolerance, or None.
        worst_time: The instant [s] of the largest violation (None if it is 0).
        at_nodes: The largest violation at the nodes t_k only.
        detail: What was worst, e.g. ``"theta2 upper"`` or ``"point link2_end"``.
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
        s = f"{self.name} {self.value:.3g} {self.unit} {rel} {self.tolerance:g}"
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
            orientation, periodicity; those that apply to the problem).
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
class Measurement(NamedTuple):
    """The raw measures at every sample instant (K = N·S + 1 of them), before any tolerance."""

    t: np.ndarray  # (K,)
    node: np.ndarray  # (K,) bool: a node t_k
    joint: np.ndarray  # (n, K) θ
    rate: np.ndarray  # (n, K) g
    depth: np.ndarray  # (n_obstacles, K) penetration depth (may be negative: clear)
    position: np.ndarray  # (K,) ‖position error‖
    orientation: np.ndarray | None  # (K,) angle [rad], pose tasks only
    periodicity: np.ndarray | None  # (n,) |θ_N − θ_0|, periodic boundary only


def _obstacle_depth(ob, robot, th: ca.SX) -> tuple[ca.SX, str]:
    """The penetration depth of an obstacle as an SX expression of θ, and its unit."""
    if isinstance(ob, SphereObstacle):
        d = robot.point(ob.point, th) - ob.center
        return ob.radius - ca.sqrt(ca.dot(d, d)), UNITS["obstacles"]
    if isinstance(ob, SegmentObstacle):
        a, b = (robot.point(p, th) for p in ob.points)
        ab = b - a
        s = ca.fmin(ca.fmax(ca.dot(ob.center - a, ab) / ca.fmax(ca.dot(ab, ab), 1e-12), 0), 1)
        d = a + s * ab - ob.center
        return ob.radius - ca.sqrt(ca.dot(d, d)), UNITS["obstacles"]
    if hasattr(ob, "penetration"):  # a user's obstacle may define its depth
        return ca.SX(ob.penetration(robot, th)), UNITS["obstacles"]
    return ob.constraint(robot, th), "r(θ) units"  # only its own distance measure is known


def _sampler(problem: Problem) -> tuple[ca.Function, ca.Function, tuple[str, ...]]:
    """The Function measuring one interval at its S sample instants, its map over the N
    intervals, and the obstacles' units.

    ``(theta_k, v_k, v_next, t_k) -> (theta (n, S), rate (n, S), depth (n_ob, S), position (1, S),
    orientation (1, S))``, integrated like :meth:`Model.violations` (RK4 with ``substeps`` steps
    over each h/S), built once per model and kept with it.
    """
    return problem.model.memo(("verdict_sampler",), lambda: _build_sampler(problem))


def _build_sampler(problem: Problem) -> tuple[ca.Function, ca.Function, tuple[str, ...]]:
    model, pb = problem.model, problem
    n, r = pb.n, model.redundancy
    th, t = ca.SX.sym("theta", n), ca.SX.sym("t")
    v0, v1 = ca.SX.sym("v", r), ca.SX.sym("v_next", r)
    h, S = model.h, SAMPLES_PER_INTERVAL
    hs = h / S
    u_of = lambda z, tj: model.control(z, v0, v1, (tj - t) / h)
    rhs = lambda z, tj: model.joint_rate(z, u_of(z, tj), tj)
    # the measures at one instant, as one SX Function of (θ, τ)
    x, tau = ca.SX.sym("x", n), ca.SX.sym("tau")
    depth_units = [_obstacle_depth(ob, pb.robot, x) for ob in pb.obstacles]
    depth = ca.vertcat(*[d for d, _ in depth_units]) if depth_units else ca.SX(0, 1)
    err = pb.kinematics.error(x, tau)
    pose = pb.task.has_orientation
    position = ca.norm_2(err[:3] if pose else err)
    if pose:
        Sm = pb.task.rotation(tau) @ pb.robot.rotation(x).T
        orientation = ca.atan2(ca.norm_2(vee(Sm - Sm.T)) / 2, (ca.trace(Sm) - 1) / 2)
    else:
        orientation = ca.SX(0)
    at = ca.Function("measure", [x, tau], [depth, position, orientation])
    z, cols = th, []
    for j in range(S):
        tj = t + j * hs
        dj, pj, oj = at(z, tj)
        cols.append((z, rhs(z, tj), dj, pj, oj))
        z = _rk4(rhs, z, tj, hs, pb.substeps)
    outs = [ca.horzcat(*[c[i] for c in cols]) for i in range(5)]
    f = ca.Function(
        "verdict_samples",
        [th, v0, v1, t],
        outs,
        ["theta", "v", "v_next", "t"],
        ["theta_s", "rate", "depth", "position", "orientation"],
    )
    return f, f.map(pb.N), tuple(u for _, u in depth_units)


def measure(problem: Problem, theta, v) -> Measurement:
    """The raw measures of a motion at the nodes and S instants per interval (private helper)."""
    f, f_map, _ = _sampler(problem)
    N, S = problem.N, SAMPLES_PER_INTERVAL
    theta = np.asarray(theta, float)
    V = np.asarray(v, float).reshape(N + 1, -1)
    t = problem.t
    out = f_map(theta[:-1].T, V[:-1].T, V[1:].T, t[:-1][None, :])
    last = f(theta[-1], V[-1], V[-1], t[-1])  # the final node: its column 0 (s = 0 with v_N)
    parts = [
        np.hstack([np.array(a, float), np.array(b, float)[:, :1]]) for a, b in zip(out, last, strict=True)
    ]
    th_s, rate, depth, position, orientation = parts
    ts = np.concatenate([(t[:-1, None] + np.arange(S)[None, :] * (problem.h / S)).ravel(), [t[-1]]])
    node = np.zeros(ts.size, bool)
    node[::S] = True
    # the node columns are the nodes themselves (the sampler starts each interval there)
    return Measurement(
        t=ts,
        node=node,
        joint=th_s,
        rate=rate,
        depth=depth,
        position=position.ravel(),
        orientation=orientation.ravel() if problem.task.has_orientation else None,
        periodicity=np.abs(theta[-1] - theta[0]) if problem.boundary == "periodic" else None,
    )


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
    side = lambda code: f"theta{code % n + 1} {'upper' if code < n else 'lower'}"
    if problem.joint_limits is not None:
        ex, code = _excess(m.joint, problem.joint_limits)
        checks.append(
            _check(
                "joint_limits", "joint_limits", ex, ts, node, tol.joint_limits, "rad", lambda k: side(code[k])
            )
        )
    _, _, units = _sampler(problem)
    for i, ob in enumerate(problem.obstacles):
        what = f"point {ob.point}" if isinstance(ob, SphereObstacle) else ""
        if isinstance(ob, SegmentObstacle):
            what = f"segment {ob.points[0]}-{ob.points[1]}"
        checks.append(
            _check(ob.name, "obstacles", m.depth[i], ts, node, tol.obstacles, units[i], lambda k, w=what: w)
        )
    if problem.velocity_limits is not None:
        ex, code = _excess(m.rate, problem.velocity_limits)
        rate = lambda code_: f"theta{code_ % n + 1} rate {'upper' if code_ < n else 'lower'}"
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
    checks.append(_check("tracking", "tracking", m.position, ts, node, tol.tracking, "length units"))
    if m.orientation is not None:
        checks.append(_check("orientation", "orientation", m.orientation, ts, node, tol.orientation, "rad"))
    if m.periodicity is not None:
        p = np.where(np.isnan(m.periodicity), np.inf, m.periodicity)
        value, i = float(p.max()), int(p.argmax())
        tf = float(ts[-1])
        checks.append(
            Check(
                name="periodicity",
                kind="periodicity",
                value=value,
                tolerance=tol.periodicity,
                unit="rad",
                time=tf if value > tol.periodicity else None,
                worst_time=tf if value > 0 else None,
                at_nodes=value,
                detail=f"theta{i + 1}" if value > 0 else "",
            )
        )
    return Verdict(tuple(checks))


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


# -- continuation ----------------------------------------------------------------------------
#: The weight a violated group starts from in :func:`solve_feasible` when its weights are all 0
#: (the penalty off): the default of :class:`~redres.Problem`.
START_WEIGHT = 100.0
#: A violation that falls by less than this factor over a round, twice in a row while its
#: weight rises, is taken for a limit no motion meets (the exterior penalty's violation falls
#: like a power of the weight when the constraints can be met).
STALL_RATIO = 0.5


def _groups(problem: Problem) -> dict[str, tuple[str, np.ndarray]]:
    """``{check name: (problem field, index mask)}``: which weights act on which check."""
    out: dict[str, tuple[str, np.ndarray]] = {}
    names = problem.state_constraint_names
    n, k = problem.n, 0
    if problem.joint_limits is not None:
        mask = np.zeros(len(names), bool)
        mask[: 2 * n] = True
        out["joint_limits"] = ("state_penalty_weights", mask)
        k = 2 * n
    for i, ob in enumerate(problem.obstacles):
        mask = np.zeros(len(names), bool)
        mask[k + i] = True
        out[ob.name] = ("state_penalty_weights", mask)
    if problem.velocity_limits is not None:
        out["velocity_limits"] = ("velocity_penalty_weights", np.ones(2 * n, bool))
    if problem.boundary == "periodic":
        out["periodicity"] = ("periodic_weights", np.ones(n, bool))
    return out


def _raise(problem: Problem, failed: list[str], factor: float, groups) -> dict[str, np.ndarray]:
    """The raised weight arrays (only the fields that change)."""
    new: dict[str, np.ndarray] = {}
    for name in failed:
        fld, mask = groups[name]
        w = new.get(fld, np.array(getattr(problem, fld), float))
        w = w.copy()
        if np.all(w[mask] == 0):
            w[mask] = START_WEIGHT
        else:
            w[mask] = w[mask] * factor
        new[fld] = w
    return new


def _weights(problem: Problem) -> dict[str, list[float]]:
    return {
        "state_penalty_weights": problem.state_penalty_weights.tolist(),
        "velocity_penalty_weights": problem.velocity_penalty_weights.tolist(),
        "periodic_weights": problem.periodic_weights.tolist(),
    }


def solve_feasible(
    problem: Problem,
    solver: Literal["direct", "indirect"] = "direct",
    *,
    theta0=None,
    tolerances: Tolerances | Mapping[str, float] | None = None,
    max_rounds: int = 8,
    factor: float = 10.0,
    initial_guess=None,
    **options,
) -> Solution:
    r"""Solve with the paper's penalties, raising them until the constraints hold (exterior penalty).

    Round 1 solves ``problem`` as it is. After each round whose :class:`Verdict` fails, the
    weights acting on each failed check are multiplied by ``factor`` — φᵢ of the violated joint
    limits (all 2n rows) or obstacle, K_t (all 2n rows) for the joint rates, K_f for the
    periodicity (a group whose weights are 0 starts at :data:`START_WEIGHT`) — and the next
    round solves ``problem.replace(...)`` with them, warm-started from the last motion. It
    stops when

    - the verdict holds (``feasible``);
    - only checks that no weight acts on fail (``tracking``, ``orientation``: the grid is too
      coarse or the task cannot be followed; refine N or change the task);
    - every failed check's violation has fallen by less than :data:`STALL_RATIO` in each of the
      last two rounds although its weights rose: no motion meets those limits together (from
      this θ(t₀)), and the verdict says which and by how much;
    - ``max_rounds`` rounds were solved.

    Each round rebuilds the model (and the NLP) for its weights: a round costs its build too.

    Args:
        problem: The problem, with its starting weights.
        solver: ``"direct"`` (:func:`~redres.solve_direct`, penalty transcription) or
            ``"indirect"`` (:func:`~redres.solve_indirect`, ``method="lbfgs"`` unless given).
        theta0: The initial pose θ(t₀) [rad], shape (n,); default ``problem.theta0``.
        tolerances: :class:`Tolerances` (or a dict) of the verdict; default the defaults.
        max_rounds: The largest number of rounds, >= 1.
        factor: The factor > 1 by which a violated group's weights rise per round.
        initial_guess: Controls (or a Solution) to start round 1 from.
        **options: Passed to the solver each round (e.g. ``ipopt_options``, ``periodic``,
            ``method``, ``max_iter``); not ``constraints`` (the continuation is the penalty form).

    Returns:
        The last round's :class:`~redres.Solution` (its ``problem`` carries the weights reached,
        its ``cost`` is Q* at those weights, its ``verdict`` the final checks; ``iterations``,
        ``solve_time`` and ``build_time`` are the sums over the rounds).
        ``extras["continuation"]`` lists every round as a dict: ``round``, the weights
        (``state_penalty_weights``, ``velocity_penalty_weights``, ``periodic_weights``),
        ``cost`` (Q* at that round's weights), ``cost_at_start_weights`` (Q* of that round's
        motion at ``problem``'s weights), ``cost_terms``, ``violations`` (each check's value),
        ``failed`` (names), ``converged``, ``status``, ``iterations``, ``solve_time``,
        ``build_time``; ``extras["continuation_stop"]`` says why it stopped (``feasible``,
        ``unfixable``, ``stalled`` or ``max_rounds``). The message ends with the same.

    Raises:
        InvalidOptionError: An unknown solver, a bad ``max_rounds`` or ``factor``, or
            ``constraints`` among the options.
    """
    from .direct import solve_direct
    from .indirect import solve_indirect

    _checks.choice("solver", solver, ("direct", "indirect"), InvalidOptionError)
    max_rounds = _checks.integer("max_rounds", max_rounds, 1, InvalidOptionError)
    factor = _checks.positive("factor", factor, InvalidOptionError)
    if factor <= 1:
        raise InvalidOptionError(f"factor must be > 1 (the weights must rise), got {factor!r}")
    if "constraints" in options:
        raise InvalidOptionError(
            "solve_feasible keeps the penalty formulation: no constraints= option (for inequality "
            "constraints use solve_direct(problem, constraints='hard'))"
        )
    tol = Tolerances.of(tolerances)
    start = problem.start_pose(theta0)
    if solver == "direct":
        solve = lambda pb, guess: solve_direct(
            pb, theta0=start, initial_guess=guess, tolerances=tol, **options
        )
        exact_cycle = options.get("periodic") == "exact"
    else:
        opts = {"method": "lbfgs"} | options
        solve = lambda pb, guess: solve_indirect(
            pb, theta0=start, initial_guess=guess, tolerances=tol, **opts
        )
        exact_cycle = False
    rounds: list[dict[str, Any]] = []
    history: dict[str, list[float]] = {}
    pb, guess, stop = problem, initial_guess, "max_rounds"
    for k in range(max_rounds):
        sol = solve(pb, guess)
        ver = sol.verdict
        failed = [c.name for c in ver.failed]
        rounds.append(
            {
                "round": k + 1,
                **_weights(pb),
                "cost": float(sol.cost),
                "cost_at_start_weights": float(problem.model.cost(start, sol.v).value),
                "cost_terms": dict(sol.cost_terms),
                "violations": ver.values(),
                "failed": failed,
                "converged": bool(sol.converged),
                "status": sol.status,
                "iterations": int(sol.iterations),
                "solve_time": float(sol.solve_time),
                "build_time": float(sol.build_time),
            }
        )
        for c in ver.checks:
            history.setdefault(c.name, []).append(c.value)
        if not failed:
            stop = "feasible"
            break
        groups = _groups(pb)
        if exact_cycle:
            groups.pop("periodicity", None)
        fixable = [f for f in failed if f in groups]
        if not fixable:
            stop = "unfixable"
            break
        if k >= 2 and all(
            f in rounds[-2]["failed"]
            and f in rounds[-3]["failed"]
            and history[f][-1] > STALL_RATIO * history[f][-2]
            and history[f][-2] > STALL_RATIO * history[f][-3]
            for f in fixable
        ):
            stop = "stalled"
            break
        if k == max_rounds - 1:
            break
        pb = pb.replace(**_raise(pb, fixable, factor, groups))
        guess = sol
    sol.extras["continuation"] = rounds
    sol.extras["continuation_stop"] = stop
    sol.iterations = sum(r["iterations"] for r in rounds)
    sol.solve_time = sum(r["solve_time"] for r in rounds)
    sol.build_time = sum(r["build_time"] for r in rounds)
    sol.message = f"{sol.message}; continuation: {_stop_message(stop, rounds, ver, factor)}"
    return sol


def _stop_message(stop: str, rounds: list[dict], ver: Verdict, factor: float) -> str:
    k = len(rounds)
    failed = "; ".join(str(c) for c in ver.failed)
    coarse = [c.name for c in ver.failed if c.at_nodes <= c.tolerance]
    grid = (
        f" ({', '.join(coarse)} within tolerance at the nodes, violated only between them: the grid is "
        "too coarse for the first-order hold there, refine N)"
        if coarse
        else ""
    )
    if stop == "feasible":
        return f"the verdict holds after {k} round(s)"
    if stop == "unfixable":
        return (
            f"after {k} round(s) only checks that no penalty weight acts on fail ({failed}): refine N "
            f"or change the task{grid}"
        )
    if stop == "stalled":
        return (
            f"the violations stopped falling while their weights rose by {factor:g}x per round "
            f"({k} rounds): no motion of this grid meets these together from this initial pose: "
            f"{failed}{grid}"
        )
    return f"max_rounds = {k} reached with {failed}{grid}"
