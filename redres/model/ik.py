r"""Inverse kinematics and start poses: a pose on the task for any reachable point.

- :func:`inverse_kinematics` finds joint angles that put the end effector at a position (and,
  for a robot with an orientation such as :class:`~redres.SerialChain`, at an orientation or
  with a tool axis along a direction), within the joint limits and clear of obstacles. It runs
  damped least squares (Levenberg–Marquardt with adaptive damping, the joint limits as a box)
  from several start poses and returns the best pose with every candidate (:class:`IKResult`).
- :func:`start_pose` chooses the pose on the self-motion manifold Γ(x(t₀)) nearest to a home
  pose: the initial pose θ(t₀) of a :class:`~redres.Problem`, found without guessing.

The error driven to zero is ``e(θ) = [x_d − f(θ); log(R_d R(θ)ᵀ)]``: the position error and the
rotation vector from R(θ) to R_d (base frame), with the geometric Jacobian ``[J_p; J_ω]``. Its
norm, the *residual*, is a position error [length units] plus the rotation angle [rad]; it
bounds the task error of :func:`~redres.task_kinematics` (whose orientation part
½ vee(R_d Rᵀ − R R_dᵀ) has norm sin φ <= φ), so a pose with residual < 1e-10 is accepted by
:meth:`Problem.start_pose <redres.Problem.start_pose>`. The rotation vector has no spurious zero
at φ = π, where ½ vee(·) vanishes. For a tool axis the rotation part is the rotation vector
that turns the axis onto the direction (:mod:`redres.model.targets`), of norm the angle φ
between them, which bounds the axis error 2 tan(φ/2) of an :class:`~redres.AxisTask` to first
order.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .. import _checks
from ..exceptions import InvalidProblemError, PoseError
from .obstacles import Obstacle
from .robots import Robot
from .targets import PoseTarget, TaskTarget
from .tasks import AxisTask, PoseTask
from .volumes import capsules_of

if TYPE_CHECKING:
    from .problem import Problem

__all__ = ["IKCandidate", "IKResult", "inverse_kinematics", "start_pose"]

_TWO_PI = 2.0 * np.pi


# -- results --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class IKCandidate:
    """The pose that one start of :func:`inverse_kinematics` led to.

    Attributes:
        theta: The pose reached [rad], shape (n,), read-only.
        start: The pose it started from [rad], shape (n,), read-only.
        residual: ‖e(θ)‖: the position error [length units] and, with an orientation, the
            rotation angle of R_d R(θ)ᵀ [rad], stacked.
        iterations: Levenberg–Marquardt steps (both stages), plus the null-space steps that
            moved the pose into the limits or out of the obstacles.
        limit_violation: Largest excursion beyond an enforced joint limit [rad]; 0 within them
            (a pose from the box-constrained stage always is).
        obstacle_value: The largest obstacle constraint value max_i r_i(θ) (<= 0: clear of every
            obstacle; −inf without obstacles).
        distance: ‖θ − reference‖ [rad]: to the given guess, else to the joint-limit midpoint
            (zeros without limits).
        reached: residual < tol.
        residual_within_limits: The residual that Levenberg–Marquardt reached inside the joint
            limits (stage 1; the same as ``residual`` when that stage reached the point).
    """

    theta: np.ndarray
    start: np.ndarray
    residual: float
    iterations: int
    limit_violation: float
    obstacle_value: float
    distance: float
    reached: bool
    residual_within_limits: float

    @property
    def within_limits(self) -> bool:
        """Whether θ is within the enforced joint limits."""
        return self.limit_violation <= 0.0

    @property
    def clear(self) -> bool:
        """Whether θ is clear of every obstacle (r_i(θ) <= 0 for all i)."""
        return self.obstacle_value <= 0.0

    @property
    def feasible(self) -> bool:
        """Reached, within the joint limits and clear of the obstacles."""
        return self.reached and self.within_limits and self.clear


@dataclass(frozen=True, eq=False)
class IKResult:
    """What :func:`inverse_kinematics` found.

    Attributes:
        theta: The best pose [rad], shape (n,), read-only: of the feasible candidates (reached,
            within the limits, clear), the one nearest to the guess (or to the joint-limit
            midpoint when no guess is given).
        residual: Its ‖e(θ)‖ (< tol when feasible).
        candidates: Every start's outcome, best first: the feasible ones by distance, then those
            that reached the point outside the limits or in an obstacle (the least violation
            first), then the rest by residual.
        tol: The residual tolerance.
        solve_time: Wall time [s].
    """

    theta: np.ndarray
    residual: float
    candidates: tuple[IKCandidate, ...]
    tol: float
    solve_time: float

    @property
    def best(self) -> IKCandidate:
        """The candidate :attr:`theta` comes from."""
        return self.candidates[0]

    @property
    def feasible(self) -> tuple[IKCandidate, ...]:
        """The feasible candidates, nearest first."""
        return tuple(c for c in self.candidates if c.feasible)

    @property
    def starts(self) -> int:
        """Number of start poses tried."""
        return len(self.candidates)

    def __repr__(self) -> str:
        return (
            f"IKResult(theta={np.round(self.theta, 6).tolist()}, residual={self.residual:.3g}, "
            f"feasible={len(self.feasible)}/{self.starts}, solve_time={self.solve_time:.3g})"
        )


class _Constraints:
    """c(θ) <= 0: the finite joint limits (θ − hi, lo − θ, when enforced) and the obstacles' rows
    (one per pair: a sphere's R² − d², a volume's penetration depth)."""

    def __init__(self, robot: Robot, obstacles: Sequence[Obstacle], lo=None, hi=None, capsules=()):
        n = robot.n
        self.names = tuple(
            ob.name if len(pairs) == 1 else f"{ob.name} {pair}"
            for ob in obstacles
            for pairs in [ob.pair_names(robot, capsules)]
            for pair in pairs
        )
        th = ca.SX.sym("theta", n)
        # the spheres' paper residual R² − d², the others' penetration depth (<= 0: clear)
        rows = [
            ob.residual(robot, th) if ob.paper_measure else ob.penetration(robot, th, capsules)
            for ob in obstacles
        ]
        r = ca.vertcat(*rows) if obstacles else ca.SX(0, 1)
        self._r = ca.Function("r", [th], [ca.vertcat(r, ca.vec(ca.jacobian(r, th)))], ["theta"], ["out"])
        self.count = len(self.names)
        rows = []
        if lo is not None:
            for i in np.flatnonzero(np.isfinite(hi)):
                rows.append((i, 1.0, hi[i]))  # θ_i − hi_i
            for i in np.flatnonzero(np.isfinite(lo)):
                rows.append((i, -1.0, lo[i]))  # lo_i − θ_i
        self._rows = rows
        self.n = n

    def obstacle_values(self, theta: np.ndarray) -> np.ndarray:
        if not self.count:
            return np.zeros(0)
        return np.array(self._r(theta), dtype=float).ravel()[: self.count]

    def obstacle_max(self, theta: np.ndarray) -> float:
        return float(self.obstacle_values(theta).max()) if self.count else -np.inf

    def evaluate(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """All constraint values, shape (k,), and their Jacobian, shape (k, n)."""
        k = self.count
        out = np.array(self._r(theta), dtype=float).ravel() if k else np.zeros(0)
        values = [out[:k]] if k else []
        G = [out[k:].reshape((self.n, k)).T] if k else []
        if self._rows:
            idx = np.array([i for i, _, _ in self._rows])
            sign = np.array([s for _, s, _ in self._rows])
            bound = np.array([b for _, _, b in self._rows])
            values.append(sign * (theta[idx] - bound))
            L = np.zeros((len(idx), self.n))
            L[np.arange(len(idx)), idx] = sign
            G.append(L)
        if not values:
            return np.zeros(0), np.zeros((0, self.n))
        return np.concatenate(values), np.vstack(G)


# -- the iterations -------------------------------------------------------------------------------
def _levenberg_marquardt(target, theta, lo, hi, tol: float, max_iter: int) -> tuple[np.ndarray, float, int]:
    r"""Box-constrained Levenberg–Marquardt on ½‖e(θ)‖², θ kept in [lo, hi].

    Step: (J_FᵀJ_F + μI) δ_F = J_Fᵀ e on the free joints F (a joint at a bound whose descent
    direction points out of the box is held there), then θ ← clip(θ + δ). μ adapts by the gain
    ratio ρ of actual to predicted decrease (Nielsen's rule).

    Returns:
        ``(theta, residual, iterations)``.
    """
    th = np.clip(theta, lo, hi)
    e, J = target.evaluate(th)
    f = float(e @ e)
    mu, nu, it = None, 2.0, 0
    g, A = J.T @ e, J.T @ J
    history = [f]
    while it < max_iter and np.sqrt(f) >= tol:
        # stagnation (a local minimum off the point, often on a face of the box): ‖e‖ fell by
        # less than 1 % over the last 10 steps
        if len(history) > 10 and f > 0.98 * history[-11]:
            break
        scale = max(float(A.diagonal().max()), 1e-12)
        if mu is None:
            mu = 1e-3 * scale
        free = ~(((th <= lo) & (g < 0)) | ((th >= hi) & (g > 0)))
        gf = g[free]
        # a stationary point of the residual (a local minimum off the target, or on a face of the box)
        if not free.any() or np.linalg.norm(gf) <= 1e-12 * np.sqrt(f * scale):
            break
        step = np.zeros_like(th)
        step[free] = np.linalg.solve(A[np.ix_(free, free)] + mu * np.eye(int(free.sum())), gf)
        trial = np.clip(th + step, lo, hi)
        e_new, J_new = target.evaluate(trial)
        f_new = float(e_new @ e_new)
        r = e - J @ (trial - th)
        predicted = f - float(r @ r)
        rho = (f - f_new) / predicted if predicted > 0 else -1.0
        it += 1
        history.append(min(f, f_new))
        if rho > 0:
            th, e, f, J = trial, e_new, f_new, J_new
            g, A = J.T @ e, J.T @ J
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
        else:
            mu *= nu
            nu *= 2.0
            if mu > 1e12 * scale:
                break
    return th, float(np.sqrt(f)), it


def _project(target, theta, movable, tol: float, max_iter: int = 12) -> tuple[np.ndarray, float]:
    """Gauss–Newton (minimum-norm) projection onto e(θ) = 0 moving only the ``movable`` joints.

    Stops at ``tol``, after ``max_iter`` steps, or when a step does not halve ‖e‖ (from a pose
    this close to Γ the convergence is quadratic; slower means the trial is too far).
    """
    th = theta.copy()
    last = np.inf
    for _ in range(max_iter):
        e, J = target.evaluate(th)
        res = float(np.linalg.norm(e))
        if res < tol or not res < 0.5 * last:
            return th, res
        last = res
        th[movable] += np.linalg.lstsq(J[:, movable], e, rcond=None)[0]
    return th, float(np.linalg.norm(target.evaluate(th)[0]))


def _null_basis(J: np.ndarray) -> np.ndarray:
    """Orthonormal columns spanning null(J), shape (n, n − rank)."""
    _, s, Vt = np.linalg.svd(J)
    rank = int(np.sum(s > 1e-10 * max(float(s.max(initial=0.0)), 1e-300)))
    return Vt[rank:].T


def _manifold_descent(
    target,
    theta: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    direction: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray | None],
    accept: Callable[[np.ndarray, np.ndarray], bool],
    tol: float,
    max_iter: int,
    halvings: int = 30,
) -> tuple[np.ndarray, int]:
    """Steps along Γ = {e(θ) = 0} within the box [lo, hi]: θ ← project(clip(θ + α d)).

    ``direction(θ, J, free)`` gives a step d in null(J[:, free]) that moves only the ``free``
    joints (None: done); the joints at a bound that a step pushes outward are held. A trial is
    taken when ``accept(trial, θ)``; α halves from 1 until one is (none after ``halvings``: done).
    The projection moves only the joints strictly inside the box, and a trial that leaves the
    box or misses Γ is refused.
    """
    th = theta.copy()
    it = 0
    for it in range(1, max_iter + 1):
        J = target.evaluate(th)[1]
        d = direction(th, J, np.ones(th.size, bool))
        if d is not None:
            held = ((th <= lo) & (d < 0)) | ((th >= hi) & (d > 0))
            if held.any():
                d = direction(th, J, ~held)
        if d is None:
            return th, it - 1
        alpha, moved = 1.0, False
        for _ in range(halvings + 1):
            trial = np.clip(th + alpha * d, lo, hi)
            trial, res = _project(target, trial, (trial > lo) & (trial < hi), tol)
            if res < tol and np.all(trial >= lo) and np.all(trial <= hi) and accept(trial, th):
                th, moved = trial, True
                break
            alpha *= 0.5
        if not moved:
            return th, it
    return th, it


_MARGIN = 1e-9


def _repair(target, theta, constraints: _Constraints, tol: float, max_iter: int = 20):
    """Move a pose on Γ into c(θ) <= 0 (joint limits, obstacles) along the null space.

    Each step solves ``∇c_V(θ) d = −(c_V(θ) + margin)`` for the violated set V, d in null(J) and
    of minimum norm (Gauss–Newton), and a trial is taken when it lowers Σ max(0, c_i + margin)²
    by at least a tenth: a Gauss–Newton step toward a reachable feasible set does, and a pose
    whose piece of Γ misses that set gives up quickly.
    """

    def violation(th):
        return float(np.sum(np.maximum(constraints.evaluate(th)[0] + _MARGIN, 0.0) ** 2))

    def direction(th, J, free):
        c, G = constraints.evaluate(th)
        if np.all(c <= 0):
            return None
        bad = c + _MARGIN > 0
        Z = _null_basis(J[:, free])
        if Z.shape[1] == 0:
            return None
        dz = np.linalg.lstsq(G[np.ix_(bad, free)] @ Z, -(c[bad] + _MARGIN), rcond=None)[0]
        d = np.zeros(th.size)
        d[free] = Z @ dz
        return d if np.linalg.norm(d) > 0 else None

    inf = np.full(theta.size, np.inf)
    return _manifold_descent(
        target,
        theta,
        -inf,
        inf,
        direction,
        lambda trial, th: violation(trial) < 0.9 * violation(th),
        tol,
        max_iter,
        halvings=6,
    )


# -- helpers --------------------------------------------------------------------------------------
def _wrap_toward(theta, reference, lo, hi, revolute) -> np.ndarray:
    """θ with each revolute joint shifted by a multiple of 2π toward ``reference``, if in [lo, hi]."""
    k = np.where(revolute, np.round((reference - theta) / _TWO_PI), 0.0)
    shifted = theta + _TWO_PI * k
    return np.where((shifted >= lo) & (shifted <= hi), shifted, theta)


def _bounds(robot: Robot, joint_limits) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(lo, hi, enforced)``: the box of the iteration (±inf when not enforced)."""
    n = robot.n
    if joint_limits is True:
        limits = robot.joint_limits
    elif joint_limits is False or joint_limits is None:
        limits = None
    else:
        limits = _checks.bounds("joint_limits", joint_limits, n)
    if limits is None:
        return np.full(n, -np.inf), np.full(n, np.inf), False
    return np.array(limits[0], float), np.array(limits[1], float), True


def _midpoint(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The box's midpoint, 0 for a joint without limits."""
    mid = np.zeros(lo.size)
    both = np.isfinite(lo) & np.isfinite(hi)
    mid[both] = 0.5 * (lo[both] + hi[both])
    return mid


def _starts(first, lo, hi, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """The given guess (clipped into the box), the box midpoint, then uniform samples in the box
    (in [−π, π] for a joint without limits)."""
    out = [] if first is None else [np.clip(first, lo, hi)]
    out.append(_midpoint(lo, hi))
    a = np.where(np.isfinite(lo), lo, -np.pi)
    b = np.where(np.isfinite(hi), hi, np.pi)
    while len(out) < count:
        out.append(rng.uniform(a, b))
    return out[:count]


def _rng(rng) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def _count(name: str, value, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InvalidProblemError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _axis_target(robot: Robot, R, axis, direction) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(axis, direction)`` of an axis target, unit (3,) each, or ``(None, None)``."""
    if direction is None:
        return None, None
    if R is not None:
        raise InvalidProblemError("give orientation= or direction= (a tool axis), not both")
    if robot.rotation(ca.SX.sym("q", robot.n)) is None:
        raise InvalidProblemError(
            f"a tool axis needs a robot with an end-effector orientation (SerialChain); "
            f"{type(robot).__name__} has none"
        )
    out = []
    for name, v in (("axis", axis), ("direction", direction)):
        v = _checks.vector(name, v, 3)
        if not np.linalg.norm(v) > 0:
            raise InvalidProblemError(f"{name} must be a nonzero 3-vector")
        out.append(v / np.linalg.norm(v))
    return out[0], out[1]


def _rotation(robot: Robot, orientation) -> np.ndarray | None:
    if orientation is None:
        return None
    if robot.rotation(ca.SX.sym("q", robot.n)) is None:
        raise InvalidProblemError(
            f"an orientation needs a robot with an end-effector orientation (SerialChain); "
            f"{type(robot).__name__} has none: pass position only"
        )
    try:
        R = np.array(orientation, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidProblemError(f"orientation must be a 3x3 rotation matrix, got {orientation!r}") from e
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InvalidProblemError(f"orientation must be a finite 3x3 rotation matrix, got shape {R.shape}")
    off = float(np.abs(R.T @ R - np.eye(3)).max())
    if off > 1e-9 or np.linalg.det(R) < 0:
        raise InvalidProblemError(
            f"orientation must be a rotation matrix (RᵀR = I to 1e-9, det R = +1), got "
            f"max|RᵀR − I| = {off:.3g}, det R = {np.linalg.det(R):.6g}; orthonormalize it first"
        )
    return R


def _reach_note(robot: Robot, position: np.ndarray) -> str:
    radii = getattr(robot, "workspace_radii", None)
    if radii is None:
        return ""
    base = getattr(robot, "base", np.zeros(position.size))
    dist = float(np.linalg.norm(position - base))
    return f"; the point is {dist:.6g} from the base, the arm reaches [{radii[0]:.6g}, {radii[1]:.6g}]"


def _fmt(x: np.ndarray) -> str:
    """A point for a message, rounding-level entries (e.g. sin π) shown as 0."""
    a = np.asarray(x, float).ravel()
    a = np.where(np.abs(a) > 1e-12 * max(1.0, float(np.abs(a).max(initial=0.0))), a, 0.0)
    return "[" + ", ".join(f"{v:.6g}" for v in a) + "]"


# -- the solver -----------------------------------------------------------------------------------
def _violation(theta, lo, hi) -> float:
    return float(np.maximum(np.maximum(lo - theta, theta - hi), 0.0).max())


def _solve(
    target,
    robot: Robot,
    starts: list[np.ndarray],
    lo,
    hi,
    enforced: bool,
    constraints: _Constraints,
    reference: np.ndarray,
    tol: float,
    max_iter: int,
) -> list[IKCandidate]:
    """One candidate per start pose, ranked best first.

    Per start: box-constrained LM; if that stops short of the point (on a face of the box), LM
    without the box from where it stopped, revolute joints shifted by 2π into the box; then, if
    the pose is outside the limits or in an obstacle, null-space steps into c(θ) <= 0.
    """
    revolute = robot.revolute
    mid = _midpoint(lo, hi)
    out = []
    for start in starts:
        th, res, it = _levenberg_marquardt(target, start, lo, hi, tol, max_iter)
        res_box = res
        if res >= tol and enforced:
            th2, res2, it2 = _levenberg_marquardt(target, th, -np.inf, np.inf, tol, max_iter)
            it += it2
            if res2 < tol:
                th, res = _wrap_toward(th2, mid, lo, hi, revolute), res2
        if res < tol and (constraints.obstacle_max(th) > 0 or _violation(th, lo, hi) > 0):
            th, steps = _repair(target, th, constraints, tol)
            res = float(np.linalg.norm(target.evaluate(th)[0]))
            it += steps
        th = _wrap_toward(th, reference, lo, hi, revolute)
        out.append(
            IKCandidate(
                theta=_checks.frozen(th.copy()),
                start=_checks.frozen(np.array(start, float)),
                residual=res,
                iterations=it,
                limit_violation=_violation(th, lo, hi) if enforced else 0.0,
                obstacle_value=constraints.obstacle_max(th),
                distance=float(np.linalg.norm(th - reference)),
                reached=res < tol,
                residual_within_limits=res_box,
            )
        )

    def rank(c: IKCandidate):
        if c.feasible:
            return (0, c.distance)
        if c.reached:
            return (1, c.limit_violation, c.obstacle_value)
        return (2, c.residual)

    return sorted(out, key=rank)


def _failure(robot, what: str, x, candidates, constraints: _Constraints, lo, hi, tol, count) -> PoseError:
    """The PoseError when no candidate is feasible; its distance is the smallest residual reached
    within the joint limits."""
    best = min(c.residual_within_limits for c in candidates)
    in_box = [c for c in candidates if c.reached and c.within_limits]
    outside = [c for c in candidates if c.reached and not c.within_limits]
    if in_box:
        c = min(in_box, key=lambda c: c.obstacle_value)
        r = constraints.obstacle_values(c.theta)
        message = (
            f"inverse_kinematics: every pose found for {what} within the joint limits hits an "
            f"obstacle ({count} starts); the least violation is {constraints.names[int(np.argmax(r))]} "
            f"with r = {r.max():.3g} > 0; try more starts= or another guess="
        )
        return PoseError(message, c.residual, tol)
    if outside:
        c = min(outside, key=lambda c: c.limit_violation)
        joints = ", ".join(
            f"{robot.joint_names[i]} at {c.theta[i]:.4g} rad (limits [{lo[i]:.4g}, {hi[i]:.4g}])"
            for i in np.flatnonzero((c.theta < lo) | (c.theta > hi))
        )
        message = (
            f"inverse_kinematics: no pose within the joint limits reaches {what} ({count} starts; "
            f"the smallest residual within them is {best:.3g}, tolerance {tol:g}): the point is "
            f"reachable only outside the limits; the pose nearest to them (residual "
            f"{c.residual:.3g}) has {joints}; pass joint_limits=False to accept such a pose"
        )
        return PoseError(message, best, tol)
    message = (
        f"inverse_kinematics: no pose reaches {what}: the smallest residual is {best:.3g} "
        f"(tolerance {tol:g}, {count} starts){_reach_note(robot, x)}"
    )
    return PoseError(message, best, tol)


def inverse_kinematics(
    robot: Robot,
    position,
    orientation=None,
    guess=None,
    joint_limits=True,
    *,
    obstacles: Sequence[Obstacle] = (),
    starts: int = 32,
    rng: int | np.random.Generator | None = 0,
    tol: float = 1e-10,
    max_iter: int = 100,
    direction=None,
    axis=(0.0, 0.0, 1.0),
    capsules=None,
    **renamed,
) -> IKResult:
    r"""Joint angles that put the end effector at ``position`` (and ``orientation``, or the tool
    ``axis`` along ``direction``).

    Damped least squares (Levenberg–Marquardt with adaptive damping) from ``starts`` start poses:
    the given ``guess`` first, then the joint-limit box's midpoint (zeros without limits), then
    uniform samples in the box (in [−π, π] for joints without limits). Per start:

    1. LM inside the joint limits (a joint at a bound is held there while the descent points
       out of the box);
    2. if that stops short of the point on a face of the box, LM without the limits from there,
       revolute joints shifted by multiples of 2π into the box;
    3. a pose on the point but outside the limits or inside an obstacle is moved along the null
       space of the Jacobian (a redundant arm) by Gauss–Newton steps on the violated
       constraints until it is within them.

    Each candidate is checked (residual < ``tol``, within the limits, clear of every obstacle);
    the feasible one nearest to the guess is returned.

    Args:
        robot: The robot.
        position: The end-effector position x_d [length units], shape (robot.dim,).
        orientation: The end-effector orientation R_d, a 3×3 rotation matrix (base frame), or
            None for position only; only for robots with an orientation (SerialChain).
        direction: The direction d the tool axis must take (base frame), shape (3,), nonzero
            (normalized), or None; instead of ``orientation``, the rotation about the axis free
            (an :class:`~redres.AxisTask`'s target).
        guess: A start pose [rad], shape (n,); the result is the feasible pose nearest to it.
        joint_limits: True: the robot's limits (none if it has none); False: none; or a
            ``(lower, upper)`` pair [rad], shape (n,) each.
        obstacles: :class:`~redres.Obstacle` objects the robot's points (or its capsules) must
            stay out of: a sphere's r(θ) = R² − d² <= 0, a volume's penetration depth <= 0.
        starts: Number of start poses, >= 1 (the guess and the midpoint count).
        rng: The random generator (or its seed) of the sampled start poses.
        tol: Largest accepted residual ‖e‖ (position error [length units] and rotation angle
            [rad], stacked), > 0.
        max_iter: Largest number of Levenberg–Marquardt steps per start and stage.
        axis: The tool axis in the end-effector frame, shape (3,), nonzero (with ``direction``).
        capsules: The link capsules the volume obstacles act on; default ``robot.capsules``.

    Returns:
        An :class:`IKResult`: the best pose, its residual, and every candidate.

    Raises:
        PoseError: No start reached the point within the limits and clear of the obstacles. The
            message says which: out of reach (the smallest residual reached; for a
            :class:`~redres.PlanarArm` its reach), reachable only outside the joint limits (the
            joints outside), or only inside an obstacle. ``distance`` is the smallest residual
            reached within the joint limits, ``tolerance`` is ``tol``, and the exception's
            ``result`` attribute holds the :class:`IKResult` with every candidate.
        InvalidProblemError: An argument of the wrong shape or value.
    """
    start = time.perf_counter()
    if not isinstance(robot, Robot):
        raise InvalidProblemError(f"robot must be a redres Robot, got {type(robot).__name__}")
    n = robot.n
    x = _checks.vector("position", position, robot.dim)
    R = _rotation(robot, orientation)
    a, d = _axis_target(robot, R, axis, direction)
    old = _checks.renamed("inverse_kinematics", renamed, {"seed": "guess", "seeds": "starts"})
    guess, starts = old.get("guess", guess), old.get("starts", starts)
    th_guess = None if guess is None else np.array(_checks.vector("guess", guess, n))
    lo, hi, enforced = _bounds(robot, joint_limits)
    count = _count("starts", starts)
    max_iter = _count("max_iter", max_iter)
    tol = _checks.scalar("tol", tol, minimum=0, strict=True)
    obstacles = tuple(obstacles)
    for ob in obstacles:
        if not isinstance(ob, Obstacle):
            raise InvalidProblemError(f"obstacles must be redres Obstacles, got {type(ob).__name__}")
        ob.check(robot)
    caps = capsules_of(capsules, robot)
    lo_c, hi_c = (lo, hi) if enforced else (None, None)
    constraints = _Constraints(robot, obstacles, lo_c, hi_c, capsules=caps)
    target = PoseTarget(robot, x, R, a, d)
    reference = _midpoint(lo, hi) if th_guess is None else th_guess
    candidates = _solve(
        target,
        robot,
        _starts(th_guess, lo, hi, count, _rng(rng)),
        lo,
        hi,
        enforced,
        constraints,
        reference,
        tol,
        max_iter,
    )
    result = IKResult(
        theta=candidates[0].theta,
        residual=candidates[0].residual,
        candidates=tuple(candidates),
        tol=tol,
        solve_time=time.perf_counter() - start,
    )
    if candidates[0].feasible:
        return result
    what = f"position {_fmt(x)}" + ("" if R is None else " with the given orientation")
    what += "" if d is None else f" with the tool axis along {_fmt(d)}"
    err = _failure(robot, what, x, candidates, constraints, lo, hi, tol, count)
    err.result = result
    raise err


def start_pose(
    problem: Problem,
    near=None,
    *,
    joint_limits: bool = True,
    avoid_obstacles: bool = True,
    starts: int = 32,
    rng: int | np.random.Generator | None = 0,
    descents: int = 4,
    max_iter: int = 200,
    **renamed,
) -> np.ndarray:
    r"""The pose on Γ(x(t₀)) nearest to a home pose: a start pose θ(t₀) for ``problem``.

    First :func:`inverse_kinematics` onto the task's start x(t₀) (and R_d(t₀) for a pose task,
    the tool axis along d(t₀) for an axis task)
    from ``near`` and other start poses; then, from the ``descents`` distinct feasible poses nearest
    to ``near`` (and from the problem's default θ₀ if it has one), ‖θ − near‖² is minimized
    along Γ by projected gradient steps, θ ← project(θ − α P(θ)(θ − near)) with P(θ) the
    projector onto null(J(θ)), staying within the joint limits (a joint at a bound is held
    there) and clear of the obstacles (a step into one is shortened). The nearest of the local
    minima found is returned.

    Args:
        problem: The problem: its robot, task, t₀, joint limits and obstacles are used.
        near: The home pose [rad], shape (n,); default the joint-limit midpoint (zeros without
            limits).
        joint_limits: Whether to stay within ``problem.joint_limits``.
        avoid_obstacles: Whether to stay clear of ``problem.obstacles``.
        starts: Number of IK start poses, >= 1.
        rng: The random generator (or its seed) of the IK start poses.
        descents: Number of IK poses (the nearest to ``near``, distinct) to descend from, >= 1.
        max_iter: Largest number of descent steps from each.

    Returns:
        The pose [rad], shape (n,), with ‖e(θ, t₀)‖ < 1e-12 (accepted by
        :meth:`Problem.start_pose <redres.Problem.start_pose>` and ``solve_*(theta0=...)``).

    Raises:
        PoseError: No pose on the task's start was found within the limits and clear of the
            obstacles (see :func:`inverse_kinematics`).
    """
    starts = _checks.renamed("start_pose", renamed, {"seeds": "starts"}).get("starts", starts)
    robot, t0 = problem.robot, problem.t0
    n = robot.n
    limits = problem.joint_limits if joint_limits else None
    lo, hi, _ = _bounds(robot, False if limits is None else limits)
    home = _midpoint(lo, hi) if near is None else np.array(_checks.vector("near", near, n))
    descents = _count("descents", descents)
    max_iter = _count("max_iter", max_iter)
    obstacles = problem.obstacles if avoid_obstacles else ()
    tol = 1e-12
    x0 = problem.task.position(t0)
    task = problem.task
    R0 = task.rotation(t0) if isinstance(task, PoseTask) else None
    axis = {"direction": task.direction(t0), "axis": task.axis} if isinstance(task, AxisTask) else {}
    try:
        ik = inverse_kinematics(
            robot,
            x0,
            R0,
            guess=home,
            joint_limits=False if limits is None else limits,
            obstacles=obstacles,
            starts=starts,
            rng=rng,
            tol=tol,
            capsules=problem.capsules,
            **axis,
        )
    except PoseError as e:
        err = PoseError(
            f"start_pose: no pose on the task's start x(t0) = {_fmt(x0)} (t0 = {t0:g}): {e}",
            e.distance,
            e.tolerance,
        )
        err.result = e.result
        raise err from e
    target = TaskTarget(problem.kinematics, t0, n)
    constraints = _Constraints(robot, obstacles, capsules=problem.capsules)
    revolute = robot.revolute

    origins: list[np.ndarray] = []
    for c in ik.feasible:
        if len(origins) >= descents:
            break
        if all(np.linalg.norm(c.theta - s) > 1e-6 for s in origins):
            origins.append(np.array(c.theta))
    if problem.theta0 is not None:
        th = _wrap_toward(np.array(problem.theta0, float), home, lo, hi, revolute)
        if _violation(th, lo, hi) <= 0 and constraints.obstacle_max(th) <= 0:
            origins.append(th)

    def direction(th, J, free):
        Jf, v = J[:, free], (th - home)[free]
        d = np.zeros(n)
        d[free] = -(v - Jf.T @ np.linalg.lstsq(Jf.T, v, rcond=None)[0])  # −P(θ)(θ − near)
        return d if np.linalg.norm(d) > 1e-12 else None

    def accept(trial, th):
        closer = np.sum((trial - home) ** 2) < np.sum((th - home) ** 2)
        return bool(closer and constraints.obstacle_max(trial) <= 0)

    best, best_dist = None, np.inf
    for s in origins:
        th, res = _project(target, s, np.ones(n, bool), tol)
        if res >= tol or _violation(th, lo, hi) > 0 or constraints.obstacle_max(th) > 0:
            continue
        th, _ = _manifold_descent(target, th, lo, hi, direction, accept, tol, max_iter)
        dist = float(np.linalg.norm(th - home))
        if dist < best_dist:
            best, best_dist = th, dist
    if best is None:  # the IK poses, projected on the task's own error, all failed the checks
        raise PoseError(
            f"start_pose: the poses found on the task's start x(t0) = {_fmt(x0)} could not be "
            "projected onto the task's error to 1e-12 within the limits and clear of the obstacles",
            ik.residual,
            tol,
        )
    return best
