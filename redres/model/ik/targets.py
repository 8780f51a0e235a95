r"""The errors that inverse kinematics drives to zero, with their Jacobians (∂e/∂θ ≈ −J).

- :class:`PoseTarget`: a position, and an orientation R_d or a tool axis along a direction d:
  ``e(θ) = [x_d − f(θ); r]`` with r the rotation vector from R(θ) to R_d, or the one that turns
  the tool axis a(θ) onto d along the great circle (φ·(a × d)/‖a × d‖, φ the angle between
  them, so ‖r‖ = φ with no spurious zero at φ = π); J = [J_p; J_ω], or [J_p; (I − aaᵀ) J_ω] for
  the axis (exact for the gradient of ½φ², the Gauss–Newton matrix where a = d);
- :class:`TaskTarget`: a problem's own task error at one time t (:func:`~redres.task_kinematics`).
"""

from __future__ import annotations

import weakref
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..tasks.rotations import vee

if TYPE_CHECKING:
    from ..robots import Robot

__all__ = ["PoseTarget", "TaskTarget", "axis_rotation_vector", "pose_function", "rotation_vector"]

_FUNCTIONS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def pose_function(robot: Robot, orientation: bool) -> ca.Function:
    """``θ -> [p; vec(R); vec(J)]`` (J = ∂p/∂θ, or the geometric [J_p; J_ω]) in one output,
    built once per robot: one call (and one conversion) per evaluation."""
    cache = _FUNCTIONS.setdefault(robot, {})
    if orientation not in cache:
        th = ca.SX.sym("theta", robot.n)
        p = robot.forward_kinematics(th)
        J = ca.jacobian(p, th)
        out = [p]
        if orientation:
            R = robot.rotation(th)
            # [ω_i]× = (∂R/∂θ_i) Rᵀ, as in task_kinematics
            Jw = [vee(ca.jacobian(ca.vec(R), th[i]).reshape((3, 3)) @ R.T) for i in range(robot.n)]
            J = ca.vertcat(J, ca.horzcat(*Jw))
            out.append(ca.vec(R))
        cache[orientation] = ca.Function("ik_pose", [th], [ca.vertcat(*out, ca.vec(J))], ["theta"], ["out"])
    return cache[orientation]


def rotation_vector(R: np.ndarray) -> np.ndarray:
    """The rotation vector φ·a (φ in [0, π]) of a rotation matrix, shape (3,)."""
    v = 0.5 * vee(R - R.T)  # sin φ · a
    s, c = float(np.linalg.norm(v)), 0.5 * (float(np.trace(R)) - 1.0)
    phi = float(np.arctan2(s, c))
    if c > 0 or s > 1e-6:
        return v if s < 1e-300 else v * (phi / s)
    # near φ = π the antisymmetric part loses the axis: take it from (R + Rᵀ)/2 − cos φ I = (1 − c) a aᵀ
    B = 0.5 * (R + R.T) - c * np.eye(3)
    k = int(np.argmax(np.diag(B)))
    a = B[:, k] / np.sqrt(max(B[k, k] * (1.0 - c), 1e-300))
    return phi * (a if a @ v >= 0 else -a)


def axis_rotation_vector(a: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The smallest rotation that turns the unit vector a onto d, as a rotation vector (3,):
    φ·(a × d)/‖a × d‖, φ = angle(a, d) ∈ [0, π]; at φ = π (no unique axis) about a direction
    normal to a."""
    v = np.cross(a, d)
    s, c = float(np.linalg.norm(v)), float(a @ d)
    phi = float(np.arctan2(s, c))
    if s > 1e-12:
        return v * (phi / s)
    if c > 0:
        return v
    w = np.cross(a, np.eye(3)[int(np.argmin(np.abs(a)))])
    return phi * w / np.linalg.norm(w)


class PoseTarget:
    """e(θ) = [x_d − f(θ); r] and J (see the module docstring), so that ∂e/∂θ ≈ −J.

    Args:
        robot: The robot.
        position: x_d, shape (dim,).
        rotation: R_d (3, 3), or None.
        axis: The tool axis in the end-effector frame, unit (3,), with ``direction``; or None.
        direction: The direction d the axis must take, unit (3,) (base frame), or None.
    """

    def __init__(self, robot: Robot, position: np.ndarray, rotation=None, axis=None, direction=None):
        self.position, self.rotation = position, rotation
        self.axis, self.direction = axis, direction
        self._turns = rotation is not None or direction is not None
        self._f = pose_function(robot, self._turns)
        self.n, self.d = robot.n, position.size

    def evaluate(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = np.array(self._f(theta), dtype=float).ravel()
        d, n = self.d, self.n
        e = self.position - out[:d]
        if not self._turns:
            return e, out[d:].reshape((n, d)).T
        R = out[d : d + 9].reshape((3, 3)).T  # vec is column-major
        J = out[d + 9 :].reshape((n, d + 3)).T
        if self.rotation is not None:
            return np.concatenate([e, rotation_vector(self.rotation @ R.T)]), J
        a = R @ self.axis
        e = np.concatenate([e, axis_rotation_vector(a, self.direction)])
        return e, np.vstack([J[:3], (np.eye(3) - np.outer(a, a)) @ J[3:]])


class TaskTarget:
    """The task error of a Problem at a time t, e(θ) = x_d(t) − f(θ) (task_kinematics), and J."""

    def __init__(self, kinematics, t: float, n: int):
        th = ca.SX.sym("theta", n)
        e, J = kinematics.error(th, float(t)), kinematics.jacobian(th)
        self.m, self.n = int(e.size1()), n
        self._f = ca.Function("task_target", [th], [ca.vertcat(e, ca.vec(J))], ["theta"], ["out"])

    def evaluate(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        out = np.array(self._f(theta), dtype=float).ravel()
        return out[: self.m], out[self.m :].reshape((self.n, self.m)).T
