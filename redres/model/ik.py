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
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .. import _checks
from ..exceptions import InvalidProblemError, PoseError
from .ik_checks import as_rng, axis_target, failure_error, format_point, orientation_target, start_poses
from .ik_steps import (
    IKConstraints,
    box_midpoint,
    joint_box,
    levenberg_marquardt,
    limit_violation,
    manifold_descent,
    project,
    repair,
    wrap_toward,
)
from .robots import Robot
from .targets import PoseTarget, TaskTarget
from .tasks.task import AxisTask, PoseTask
from .world.capsule import capsules_of
from .world.obstacle import Obstacle

if TYPE_CHECKING:
    from .problem import Problem

__all__ = ["IKCandidate", "IKResult", "inverse_kinematics", "start_pose"]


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
    lo, hi, _ = joint_box(robot, False if limits is None else limits)
    home = box_midpoint(lo, hi) if near is None else np.array(_checks.vector("near", near, n))
    descents = _checks.integer("descents", descents, 1)
    max_iter = _checks.integer("max_iter", max_iter, 1)
    obstacles = problem.obstacles if avoid_obstacles else ()
    tol = 1e-12
    x0 = problem.task.position(t0)
    ik = _ik_on_start(problem, home, False if limits is None else limits, obstacles, starts, rng, tol)
    constraints = IKConstraints(robot, obstacles, capsules=problem.capsules)
    origins = _descent_origins(problem, ik, home, lo, hi, constraints, descents)
    target = TaskTarget(problem.kinematics, t0, n)
    best = _nearest_on_manifold(target, origins, home, lo, hi, constraints, tol, max_iter)
    if best is None:  # the IK poses, projected on the task's own error, all failed the checks
        raise PoseError(
            f"start_pose: the poses found on the task's start x(t0) = {format_point(x0)} could not be "
            "projected onto the task's error to 1e-12 within the limits and clear of the obstacles",
            ik.residual,
            tol,
        )
    return best


def _ik_on_start(problem: Problem, home, joint_limits, obstacles, starts, rng, tol: float) -> IKResult:
    """:func:`inverse_kinematics` onto the task's start x(t₀) (with R_d(t₀) for a pose task, the
    tool axis along d(t₀) for an axis task) from ``home``; a failure re-raised as a
    :class:`~redres.PoseError` that names the task's start."""
    task, t0 = problem.task, problem.t0
    x0 = task.position(t0)
    R0 = task.rotation(t0) if isinstance(task, PoseTask) else None
    axis = {"direction": task.direction(t0), "axis": task.axis} if isinstance(task, AxisTask) else {}
    try:
        return inverse_kinematics(
            problem.robot,
            x0,
            R0,
            guess=home,
            joint_limits=joint_limits,
            obstacles=obstacles,
            starts=starts,
            rng=rng,
            tol=tol,
            capsules=problem.capsules,
            **axis,
        )
    except PoseError as e:
        err = PoseError(
            f"start_pose: no pose on the task's start x(t0) = {format_point(x0)} (t0 = {t0:g}): {e}",
            e.distance,
            e.tolerance,
        )
        err.result = e.result
        raise err from e


def _descent_origins(
    problem: Problem, ik: IKResult, home, lo, hi, constraints: IKConstraints, descents: int
) -> list[np.ndarray]:
    """The ``descents`` distinct feasible IK poses nearest to ``home``, then the problem's default
    θ₀ (shifted by 2π toward ``home``) if it has one within the limits and clear of the obstacles."""
    origins: list[np.ndarray] = []
    for c in ik.feasible:
        if len(origins) >= descents:
            break
        if all(np.linalg.norm(c.theta - s) > 1e-6 for s in origins):
            origins.append(np.array(c.theta))
    if problem.theta0 is not None:
        th = wrap_toward(np.array(problem.theta0, float), home, lo, hi, problem.robot.revolute)
        if limit_violation(th, lo, hi) <= 0 and constraints.obstacle_max(th) <= 0:
            origins.append(th)
    return origins


def _nearest_on_manifold(
    target, origins, home, lo, hi, constraints: IKConstraints, tol: float, max_iter: int
) -> np.ndarray | None:
    """From each origin projected onto Γ (within the limits, clear of the obstacles), projected
    gradient steps on ‖θ − home‖² along Γ; the nearest local minimum to ``home``, or None when no
    origin passed the checks."""
    n = home.size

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
        th, res = project(target, s, np.ones(n, bool), tol)
        if res >= tol or limit_violation(th, lo, hi) > 0 or constraints.obstacle_max(th) > 0:
            continue
        th, _ = manifold_descent(target, th, lo, hi, direction, accept, tol, max_iter)
        dist = float(np.linalg.norm(th - home))
        if dist < best_dist:
            best, best_dist = th, dist
    return best
