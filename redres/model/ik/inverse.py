r"""Inverse kinematics: joint angles that put the end effector at a position.

:func:`inverse_kinematics` finds joint angles that put the end effector at a position (and, for a
robot with an orientation such as :class:`~redres.SerialChain`, at an orientation or with a tool
axis along a direction), within the joint limits and clear of obstacles. It runs damped least
squares (Levenberg–Marquardt with adaptive damping, the joint limits as a box) from several
start poses and returns the best pose with every candidate (:class:`IKResult`).

The error driven to zero is ``e(θ) = [x_d − f(θ); log(R_d R(θ)ᵀ)]``: the position error and the
rotation vector from R(θ) to R_d (base frame), with the geometric Jacobian ``[J_p; J_ω]``. Its
norm, the *residual*, is a position error [length units] plus the rotation angle [rad]; it
bounds the task error of :func:`~redres.task_kinematics` (whose orientation part
½ vee(R_d Rᵀ − R R_dᵀ) has norm sin φ <= φ), so a pose with residual < 1e-10 is accepted by
:meth:`Problem.start_pose <redres.Problem.start_pose>`. The rotation vector has no spurious zero
at φ = π, where ½ vee(·) vanishes. For a tool axis the rotation part is the rotation vector
that turns the axis onto the direction (:mod:`redres.model.ik.targets`), of norm the angle φ
between them, which bounds the axis error 2 tan(φ/2) of an :class:`~redres.AxisTask` to first
order.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ... import _checks
from ...exceptions import InvalidProblemError
from ..robots import Robot
from ..world.capsule import capsules_of
from ..world.obstacle import Obstacle
from .checks import as_rng, axis_target, failure_error, format_point, orientation_target, start_poses
from .steps import (
    IKConstraints,
    box_midpoint,
    joint_box,
    levenberg_marquardt,
    limit_violation,
    repair,
    wrap_toward,
)
from .targets import PoseTarget

__all__ = ["IKCandidate", "IKResult", "inverse_kinematics"]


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


# -- the solver -----------------------------------------------------------------------------------
def _solve(
    target,
    robot: Robot,
    starts: list[np.ndarray],
    lo,
    hi,
    enforced: bool,
    constraints: IKConstraints,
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
    mid = box_midpoint(lo, hi)
    out = []
    for start in starts:
        th, res, it = levenberg_marquardt(target, start, lo, hi, tol, max_iter)
        res_box = res
        if res >= tol and enforced:
            th2, res2, it2 = levenberg_marquardt(target, th, -np.inf, np.inf, tol, max_iter)
            it += it2
            if res2 < tol:
                th, res = wrap_toward(th2, mid, lo, hi, revolute), res2
        if res < tol and (constraints.obstacle_max(th) > 0 or limit_violation(th, lo, hi) > 0):
            th, steps = repair(target, th, constraints, tol)
            res = float(np.linalg.norm(target.evaluate(th)[0]))
            it += steps
        th = wrap_toward(th, reference, lo, hi, revolute)
        out.append(
            IKCandidate(
                theta=_checks.frozen(th.copy()),
                start=_checks.frozen(np.array(start, float)),
                residual=res,
                iterations=it,
                limit_violation=limit_violation(th, lo, hi) if enforced else 0.0,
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
    R = orientation_target(robot, orientation)
    a, d = axis_target(robot, R, axis, direction)
    old = _checks.renamed("inverse_kinematics", renamed, {"seed": "guess", "seeds": "starts"})
    guess, starts = old.get("guess", guess), old.get("starts", starts)
    th_guess = None if guess is None else np.array(_checks.vector("guess", guess, n))
    lo, hi, enforced = joint_box(robot, joint_limits)
    count = _checks.integer("starts", starts, 1)
    max_iter = _checks.integer("max_iter", max_iter, 1)
    tol = _checks.scalar("tol", tol, minimum=0, strict=True)
    obstacles = tuple(obstacles)
    for ob in obstacles:
        if not isinstance(ob, Obstacle):
            raise InvalidProblemError(f"obstacles must be redres Obstacles, got {type(ob).__name__}")
        ob.check(robot)
    caps = capsules_of(capsules, robot)
    lo_c, hi_c = (lo, hi) if enforced else (None, None)
    constraints = IKConstraints(robot, obstacles, lo_c, hi_c, capsules=caps)
    target = PoseTarget(robot, x, R, a, d)
    reference = box_midpoint(lo, hi) if th_guess is None else th_guess
    candidates = _solve(
        target,
        robot,
        start_poses(th_guess, lo, hi, count, as_rng(rng)),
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
    what = f"position {format_point(x)}" + ("" if R is None else " with the given orientation")
    what += "" if d is None else f" with the tool axis along {format_point(d)}"
    err = failure_error(robot, what, x, candidates, constraints, lo, hi, tol, count)
    err.result = result
    raise err
