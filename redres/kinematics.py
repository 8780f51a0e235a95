r"""The kinematics layer between robots, tasks and the model.

What every other module needs to know of a robot driving a task, as public CasADi Functions and
numpy helpers:

- :func:`task_kinematics` turns a robot and a task into the task error
  ``e(θ, t) = x_d(t) − f(θ)`` (for a :class:`~redres.PoseTask` also the orientation error) and
  the task Jacobian ``J(θ)`` (∂f/∂θ, or the geometric ``[J_p; J_ω]``);
- :func:`null_space_basis` gives orthonormal rows spanning null(J) as a smooth SX expression,
  and :func:`null_directions` chooses its joint directions once per problem (never from a start
  pose);
- :func:`project_to_manifold` is *the* Gauss–Newton (minimum-norm) projection of a pose onto the
  self-motion manifold Γ(x(t)) = {θ : e(θ, t) = 0};
- :func:`vee` is the vector of a skew-symmetric matrix;
- :func:`function_hash` is the content hash that fingerprints are made of.
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

from .exceptions import PoseError

if TYPE_CHECKING:
    from .robots import Robot
    from .tasks import Task

__all__ = [
    "TaskKinematics",
    "function_hash",
    "null_directions",
    "null_space_basis",
    "project_to_manifold",
    "task_kinematics",
    "vee",
]


class TaskKinematics(NamedTuple):
    """The task error and Jacobian of a robot driving a task.

    Attributes:
        error: ``error(theta (n,), t) -> e (m,)``: x_d(t) − f(θ); for a pose task the last three
            entries are the orientation error ½ vee(R_d Rᵀ − R R_dᵀ) (≈ the rotation vector from R
            to R_d, base frame).
        jacobian: ``jacobian(theta (n,)) -> J (m, n)``: ∂f/∂θ, or the geometric [J_p; J_ω].
    """

    error: ca.Function
    jacobian: ca.Function


def vee(S):
    """The vector (3,) of a skew-symmetric 3×3 matrix ``S`` (CasADi or numpy)."""
    if isinstance(S, np.ndarray):
        return np.array([S[2, 1], S[0, 2], S[1, 0]])
    return ca.vertcat(S[2, 1], S[0, 2], S[1, 0])


def task_kinematics(robot: Robot, task: Task) -> TaskKinematics:
    """The task error and task Jacobian Functions of ``robot`` driving ``task``.

    A task with an orientation (``task.rotation`` defined, as for :class:`~redres.PoseTask`)
    uses the geometric Jacobian: rows 4–6 map joint rates to the end effector's angular
    velocity in the base frame, ω = J_ω θ̇.

    The Jacobian is the robot's closed form (:meth:`~redres.Robot.geometric_jacobian`, from
    the joint axes and origins, O(n)) where it has one, else autodiff of f(θ) (and of R(θ)).
    """
    th, t = ca.SX.sym("theta", robot.n), ca.SX.sym("t")
    p = robot.forward_kinematics(th)
    err = task.position(t) - p
    J = robot.geometric_jacobian(th, orientation=task.has_orientation)
    if task.has_orientation:
        R, Rd = robot.rotation(th), task.rotation(t)
        S = Rd @ R.T
        err = ca.vertcat(err, 0.5 * vee(S - S.T))
    if J is None:
        J = ca.jacobian(p, th)
        if task.has_orientation:  # [ω_i]× = (∂R/∂θ_i) Rᵀ
            Jw = [vee(ca.jacobian(ca.vec(R), th[i]).reshape((3, 3)) @ R.T) for i in range(robot.n)]
            J = ca.vertcat(J, ca.horzcat(*Jw))
    return TaskKinematics(
        ca.Function("task_error", [th, t], [err], ["theta", "t"], ["e"]),
        ca.Function("task_jacobian", [th], [J], ["theta"], ["J"]),
    )


def null_space_basis(J: ca.SX, directions: tuple[int, ...] | None = None) -> ca.SX:
    r"""Orthonormal rows Z, shape (n − m, n), spanning the null space of J (Z Jᵀ = 0, Z Zᵀ = I).

    Smooth in θ wherever it is defined, because the controls of every interval are held in these
    coordinates (:mod:`redres.model`):

    - n − m = 1: the normalized generalized cross product of J's rows (the cofactors), smooth
      wherever J has full rank (no choice of any kind);
    - n − m >= 2: the joint directions e_j, j in ``directions`` (n − m of them), projected on
      null(J) by P = I − J⁺J and orthonormalized by Gram–Schmidt. It is defined where those
      projections are independent; :func:`null_directions` picks the directions that are best
      conditioned over the task's whole self-motion manifold.
    """
    m, n = J.shape
    if n - m == 1:
        cof = [(-1) ** i * ca.det(ca.horzcat(J[:, :i], J[:, i + 1 :])) for i in range(n)]
        z = ca.vertcat(*cof)
        return (z / ca.sqrt(ca.dot(z, z) + 1e-24)).T  # smooth; 0 (no self-motion) where J is singular
    if directions is None or len(directions) != n - m:
        raise ValueError(f"null_space_basis needs {n - m} joint directions for n - m = {n - m}")
    P = ca.SX.eye(n) - ca.solve(J @ J.T + 1e-12 * ca.SX.eye(m), J).T @ J
    rows: list[ca.SX] = []
    for j in directions:
        v = P[:, j]
        for q in rows:
            v = v - ca.dot(q, v) * q
        rows.append(v / ca.sqrt(ca.dot(v, v) + 1e-24))
    return ca.horzcat(*rows).T


def null_directions(problem, samples: int = 48, seed: int = 0) -> tuple[int, ...] | None:
    """The n − m joint directions of :func:`null_space_basis` for a problem (None if n − m = 1).

    Poses are sampled on the self-motion manifolds Γ(x(t)) of the task (random joint angles at
    random times t, projected by Gauss–Newton); for every choice of n − m joints the smallest
    singular value of P(θ)E (E the chosen columns of I) is taken over the samples, and the
    choice with the largest such value wins: the basis is then as well conditioned as it can be
    over the whole manifold. It depends on the robot and the task only, never on a start pose.
    """
    from itertools import combinations

    n, m = problem.n, problem.m
    if n - m == 1:
        return None
    rng = np.random.default_rng(seed)
    box = (-np.pi * np.ones(n), np.pi * np.ones(n))
    lo, hi = box if problem.joint_limits is None else problem.joint_limits
    lo, hi = np.maximum(lo, -np.pi), np.minimum(hi, np.pi)
    times = rng.uniform(problem.t0, problem.tf, samples)
    poses = []
    for th, t in zip(rng.uniform(lo, hi, (samples, n)), times, strict=True):
        try:
            poses.append(project_to_manifold(problem.kinematics, th, t, tol=1e-8, max_iter=30))
        except PoseError:
            continue
    if not poses:  # nothing reachable found: condition the basis over the joint box instead
        poses = list(rng.uniform(lo, hi, (samples, n)))
    Ps = []
    for th in poses:
        J = np.array(problem.kinematics.jacobian(th), dtype=float)
        Ps.append(np.eye(n) - np.linalg.pinv(J) @ J)
    best, choice = -1.0, tuple(range(m, n))
    for cols in combinations(range(n), n - m):
        worst = min(np.linalg.svd(P[:, cols], compute_uv=False)[-1] for P in Ps)
        if worst > best:
            best, choice = worst, cols
    return tuple(int(c) for c in choice)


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
    err = np.array(kinematics.error(th, t), dtype=float).ravel()
    for _ in range(max_iter):
        if np.linalg.norm(err) < tol:
            return th
        J = np.array(kinematics.jacobian(th), dtype=float)
        th = th + np.linalg.lstsq(J, err, rcond=None)[0]
        err = np.array(kinematics.error(th, t), dtype=float).ravel()
    residual = float(np.linalg.norm(err))
    limit = tol if accept is None else accept
    if residual < tol or residual <= limit:
        return th
    raise PoseError(
        f"Gauss-Newton projection onto the self-motion manifold did not converge (residual "
        f"{residual:.3g} > {limit:g}): the pose is singular or the point is out of reach; "
        "redres.inverse_kinematics finds a pose from several seeds",
        residual,
        limit,
    )


def function_hash(*items) -> str:
    """A short content hash (16 hex digits) of CasADi Functions, arrays and plain values.

    Functions are hashed by their serialized form, arrays by dtype, shape and bytes, everything
    else by ``repr``; two objects with equal hashes give the same results.
    """
    h = hashlib.sha256()
    for x in items:
        if isinstance(x, ca.Function):
            h.update(x.serialize().encode())
        elif isinstance(x, np.ndarray):
            h.update(f"{x.dtype}{x.shape}".encode() + np.ascontiguousarray(x).tobytes())
        else:
            h.update(repr(x).encode())
        h.update(b"\x00")
    return h.hexdigest()[:16]
