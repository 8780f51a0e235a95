r"""A start pose θ(t₀) for a problem: the pose on the self-motion manifold Γ(x(t₀)) nearest to a home
pose, found without guessing (:func:`start_pose`): inverse kinematics onto the task's start,
then projected gradient steps along Γ toward the home pose."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ... import _checks
from ...exceptions import PoseError
from ..tasks.task import AxisTask, PoseTask
from .checks import format_point
from .inverse import IKResult, inverse_kinematics
from .steps import (
    IKConstraints,
    box_midpoint,
    joint_box,
    limit_violation,
    manifold_descent,
    project,
    wrap_toward,
)
from .targets import TaskTarget

if TYPE_CHECKING:
    from ..problem import Problem

__all__ = ["start_pose"]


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
