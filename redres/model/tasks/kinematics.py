r"""A robot driving a task: the task error and Jacobian as CasADi Functions, and the projection of
poses onto the self-motion manifold.

- :func:`task_kinematics` turns a robot and a task into the task error
  ``e(θ, t) = x_d(t) − f(θ)`` (for a :class:`~redres.PoseTask` also the orientation error) and
  the task Jacobian ``J(θ)`` (∂f/∂θ, or the geometric ``[J_p; J_ω]``);
- :func:`project_to_manifold` is *the* Gauss–Newton (minimum-norm) projection of a pose onto the
  self-motion manifold Γ(x(t)) = {θ : e(θ, t) = 0}, :func:`project_poses` the same for many
  poses at once (one mapped call per step), from the box :func:`sample_box` draws poses in.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple, TypeGuard

import casadi as ca
import numpy as np

from ..._casadi import evaluate
from ...exceptions import InvalidProblemError, PoseError
from .rotations import vee

if TYPE_CHECKING:
    from ..robots import Robot
    from .task import AxisTask, PoseTask, Task

__all__ = [
    "TaskKinematics",
    "axial",
    "mapped",
    "oriented",
    "project_poses",
    "project_to_manifold",
    "sample_box",
    "task_kinematics",
]


class TaskKinematics(NamedTuple):
    """The task error and Jacobian of a robot driving a task.

    Attributes:
        error: ``error(theta (n,), t) -> e (m,)``: x_d(t) − f(θ); for a pose task the last three
            entries are the orientation error ½ vee(R_d Rᵀ − R R_dᵀ) (≈ the rotation vector from R
            to R_d, base frame), for an axis task the last two the axis error (norm 2 tan(φ/2)).
        jacobian: ``jacobian(theta (n,)) -> J (m, n)``: ∂f/∂θ, or the geometric [J_p; J_ω] (for
            an axis task [J_p; T(a) J_ω]).
    """

    error: ca.Function
    jacobian: ca.Function


def oriented(task: Task) -> TypeGuard[PoseTask]:
    """Whether ``task`` has an orientation R_d(t) (the interface of a :class:`~redres.PoseTask`)."""
    return task.has_orientation


def axial(task: Task) -> TypeGuard[AxisTask]:
    """Whether ``task`` has a tool axis (the interface of an :class:`~redres.AxisTask`)."""
    return task.has_axis


def task_kinematics(robot: Robot, task: Task) -> TaskKinematics:
    """The task error and task Jacobian Functions of ``robot`` driving ``task``.

    A task with an orientation (``task.has_orientation``, as for :class:`~redres.PoseTask`)
    uses the geometric Jacobian: rows 4–6 map joint rates to the end effector's angular
    velocity in the base frame, ω = J_ω θ̇. A task with a tool axis (:class:`~redres.AxisTask`)
    has rows 4–5 ``T(a) J_ω``, the angular velocity normal to the tool axis a(θ) in the
    task's frame T(a), and the axis error ``2 T(d)(a × d)/(1 + a·d)`` (see the class).

    The Jacobian is the robot's closed form (:meth:`~redres.Robot.geometric_jacobian`, from
    the joint axes and origins, O(n)) where it has one, else autodiff of f(θ) (and of R(θ)).

    Raises:
        InvalidProblemError: The task turns (an orientation or a tool axis) and the robot has no
            orientation R(θ).
    """
    th, t = ca.SX.sym("theta", robot.n), ca.SX.sym("t")
    p = robot.forward_kinematics(th)
    err = task.position(t) - p
    turns = task.has_orientation or task.has_axis
    J = robot.geometric_jacobian(th, orientation=turns)
    R = robot.rotation(th) if turns else None
    if turns and R is None:
        raise InvalidProblemError(f"a {type(task).__name__} needs a robot with an orientation R(θ)")
    if J is None:
        J = ca.jacobian(p, th)
        if R is not None:  # [ω_i]× = (∂R/∂θ_i) Rᵀ
            Jw = [vee(ca.jacobian(ca.vec(R), th[i]).reshape((3, 3)) @ R.T) for i in range(robot.n)]
            J = ca.vertcat(J, ca.horzcat(*Jw))
    if R is not None and oriented(task):
        S = task.rotation(t) @ R.T
        err = ca.vertcat(err, 0.5 * vee(S - S.T))
    elif R is not None and axial(task):
        a, d = R @ ca.DM(task.axis), task.direction(t)
        err = ca.vertcat(err, 2 * task.tangent_frame(d) @ ca.cross(a, d) / ca.fmax(1 + ca.dot(a, d), 1e-12))
        J = ca.vertcat(J[:3, :], task.tangent_frame(a) @ J[3:, :])
    return TaskKinematics(
        ca.Function("task_error", [th, t], [err], ["theta", "t"], ["e"]),
        ca.Function("task_jacobian", [th], [J], ["theta"], ["J"]),
    )


def project_poses(
    kinematics: TaskKinematics, thetas, times, tol: float, max_iter: int
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`project_to_manifold` of K poses at once (one mapped CasADi call per Gauss–Newton step).

    Each pose takes the steps its own projection would (θ ← θ + J⁺e, J⁺ by the SVD with
    lstsq's cut-off, all poses at once), and stops when ‖e‖ < ``tol``.

    Args:
        kinematics: The task error and Jacobian.
        thetas: Poses [rad], shape (K, n).
        times: The time [s] of each pose's task point, shape (K,).
        tol: ‖e‖ at which a pose stops.
        max_iter: Largest number of steps.

    Returns:
        ``(poses (K, n), converged (K,))``: the projected poses and which reached ``tol``.
    """
    th = np.array(thetas, dtype=float)
    times = np.asarray(times, float).reshape(-1, 1)
    err = mapped(kinematics.error, th, times)
    active = np.linalg.norm(err, axis=1) >= tol
    for _ in range(max_iter):
        if not active.any():
            break
        idx = np.flatnonzero(active)
        Js = mapped(kinematics.jacobian, th[idx])
        cut = np.finfo(float).eps * max(Js.shape[1:])
        th[idx] += (np.linalg.pinv(Js, rtol=cut) @ err[idx][:, :, None])[:, :, 0]
        err[idx] = mapped(kinematics.error, th[idx], times[idx])
        active[idx] = np.linalg.norm(err[idx], axis=1) >= tol
    return th, ~active


def sample_box(revolute, joint_limits, revolute_within_limits: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The box ``(lo, hi)``, (n,) each, that random poses are drawn from.

    A revolute joint spans one turn, [−π, π] (within its joint limits when
    ``revolute_within_limits``); a prismatic joint [m] spans its joint limits, a side without a
    limit 2π beyond the other one ([−π, π] without either).

    Args:
        revolute: Which joints are revolute, (n,) bool (:attr:`Robot.revolute <redres.Robot.revolute>`).
        joint_limits: ``(lower, upper)``, (n,) each, or None.
        revolute_within_limits: Whether revolute joints stay within their limits.
    """
    rev = np.asarray(revolute, bool)
    lo, hi = np.full(rev.size, -np.pi), np.full(rev.size, np.pi)
    if joint_limits is None:
        return lo, hi
    jlo, jhi = (np.asarray(b, float) for b in joint_limits)
    if revolute_within_limits:
        lo, hi = np.maximum(jlo, -np.pi), np.minimum(jhi, np.pi)
    plo = np.where(np.isfinite(jlo), jlo, np.where(np.isfinite(jhi), jhi - 2 * np.pi, -np.pi))
    phi = np.where(np.isfinite(jhi), jhi, plo + 2 * np.pi)
    return np.where(rev, lo, plo), np.where(rev, hi, phi)


def project_to_manifold(
    kinematics: TaskKinematics,
    theta,
    t: float,
    tol: float = 1e-12,
    max_iter: int = 60,
    accept: float | None = None,
) -> np.ndarray:
    """Gauss–Newton (minimum-norm) projection of a pose onto Γ(x(t)) = {θ : e(θ, t) = 0}.

    Each step is θ ← θ + J⁺(θ) e(θ, t) (least squares), which moves θ the least to first order.

    Args:
        kinematics: The task error and Jacobian (:func:`task_kinematics`).
        theta: The pose [rad], shape (n,).
        t: The time [s] whose task point to project on.
        tol: ‖e‖ [task units] at which the iteration stops.
        max_iter: Largest number of Gauss–Newton steps.
        accept: Largest ‖e‖ accepted after ``max_iter`` steps (default ``tol``).

    Returns:
        The projected pose, shape (n,), with ‖e‖ < tol (or <= accept).

    Raises:
        PoseError: The iteration did not reach ``tol`` (a singular or unreachable pose), with the
            residual it reached.
    """
    th = np.array(theta, dtype=float).reshape(-1)
    err = evaluate(kinematics.error, th, t)[0].ravel()
    for _ in range(max_iter):
        if np.linalg.norm(err) < tol:
            return th
        J = evaluate(kinematics.jacobian, th)[0]
        th = th + np.linalg.lstsq(J, err, rcond=None)[0]
        err = evaluate(kinematics.error, th, t)[0].ravel()
    residual = float(np.linalg.norm(err))
    limit = tol if accept is None else accept
    if residual < tol or residual <= limit:
        return th
    raise PoseError(
        f"Gauss-Newton projection onto the self-motion manifold did not converge (residual "
        f"{residual:.3g} > {limit:g}): the pose is singular or the point is out of reach; "
        "redres.inverse_kinematics finds a pose from several start poses",
        residual,
        limit,
    )


def mapped(f: ca.Function, *columns: np.ndarray) -> np.ndarray:
    """``f`` at K points in one mapped call: ``columns`` (K, ·) each, the output (K, *shape)."""
    K = columns[0].shape[0]
    out = np.array(f.map(K)(*[np.asarray(c, float).reshape(K, -1).T for c in columns]), dtype=float)
    rows, cols = f.size_out(0)
    return np.moveaxis(out.reshape(rows, K, cols), 1, 0) if cols > 1 else out.T
