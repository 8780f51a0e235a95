"""Tasks: the desired end-effector path x(t) and its rate ẋ(t) as CasADi functions of t."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import overload

import casadi as ca
import numpy as np

from ... import _checks
from ..._casadi import function_hash
from ...exceptions import InvalidProblemError
from .rotations import vee

__all__ = ["AxisTask", "Circle", "PoseTask", "Task"]


class Task(_checks.Sealed):
    """A desired end-effector path.

    A task is fixed once made (assigning an attribute raises :class:`~redres.ImmutableError`):
    a :class:`~redres.Problem` derives its model from the task it is given.

    Args:
        position: The path x(t): a CasADi Function of one scalar input, or a Python callable
            that maps a CasADi ``SX`` scalar ``t`` [s] to an expression of shape (m,).
        period: The period [s] of a cyclic path, or None.
        name: A label for reports.

    The rate ẋ(t) is the exact derivative of x(t), by CasADi autodiff.
    """

    def __init__(
        self,
        position: ca.Function | Callable[[ca.SX], ca.SX],
        period: float | None = None,
        name: str = "task",
    ):
        t = ca.SX.sym("t")
        try:
            x = position(t)
        except Exception as e:  # the user's expression: report what failed
            raise InvalidProblemError(f"task position(t) failed on a CasADi symbol: {e}") from e
        x = x[0] if isinstance(x, (tuple, list)) else x
        if isinstance(x, str | bytes):
            raise InvalidProblemError(
                f"task position(t) must return a CasADi expression or numbers, got {x!r:.40}"
            )
        try:
            x = ca.SX(x) if not isinstance(x, ca.SX) else x
        except (NotImplementedError, TypeError, ValueError, RuntimeError) as e:
            raise InvalidProblemError(
                f"task position(t) must return a CasADi expression or numbers, got {type(x).__name__}"
            ) from e
        if x.size2() != 1:
            x = ca.vec(x)
        if x.numel() < 1:
            raise InvalidProblemError("task position(t) must have at least one component")
        self.dim = int(x.size1())
        self._x = ca.Function("x", [t], [x], ["t"], ["x"])
        self._xdot = ca.Function("xdot", [t], [ca.jacobian(x, t)], ["t"], ["xdot"])
        self.period = None if period is None else _checks.scalar("period", period, minimum=0, strict=True)
        self.name = name

    #: Whether the task also prescribes an orientation (rows 4–6 of a pose task).
    has_orientation = False
    #: Whether the task also prescribes the direction of one tool axis (rows 4–5 of an
    #: :class:`AxisTask`).
    has_axis = False

    def position(self, t):
        """x(t): shape (m,) for a scalar t, (len(t), m) for an array of times."""
        return self._eval(self._x, t)

    @property
    def position_function(self) -> ca.Function:
        """x(t) as a CasADi Function ``t -> x`` (the position part of a pose task)."""
        return self._x

    @property
    def velocity_function(self) -> ca.Function:
        """ẋ(t) as a CasADi Function ``t -> xdot`` (the twist [ṗ; ω] of a pose task)."""
        return self._xdot

    def fingerprint(self) -> str:
        """A content hash of everything that changes results: x(t), ẋ(t) (and R_d(t)), period."""
        parts = [self._x, self._xdot, self.period, type(self).__name__]
        if isinstance(self, PoseTask):
            parts.append(self.rotation_function)
        return function_hash(*parts)

    def velocity(self, t):
        """ẋ(t): shape (m,) for a scalar t, (len(t), m) for an array of times."""
        return self._eval(self._xdot, t)

    @staticmethod
    def _eval(f: ca.Function, t):
        if isinstance(t, (ca.SX, ca.MX)):
            return f(t)
        t = np.asarray(t, dtype=float)
        if t.ndim == 0:
            return np.array(f(float(t)), dtype=float).reshape(-1)
        return np.array(f.map(t.size)(t.reshape(1, -1)), dtype=float).T

    def __repr__(self) -> str:
        return f"Task(name={self.name!r}, dim={self.dim}, period={self.period})"


class Circle(Task):
    r"""A circle traced at constant speed, in the plane or in any plane of space.

    .. math:: x(t) = c + r\,(\cos\varphi(t)\,e_1 + \sin\varphi(t)\,e_2),\quad
              \varphi(t) = \varphi_0 \pm 2\pi t / T

    (``+`` counter-clockwise about the normal). In 2-D e₁, e₂ are the x and y axes; in 3-D they
    span the plane through c normal to ``normal`` (e₁ is the x axis projected onto it, or the y
    axis if the normal is along x, and e₂ = normal × e₁). The paper's task (eq. 36),
    x(t) = (3 − cos 2πt, −sin 2πt), is ``Circle(center=(3, 0), radius=1, period=1, start_angle=π)``.

    Args:
        center: Center c, shape (2,) or (3,) [length units].
        radius: Radius r > 0 [length units].
        period: Time T > 0 [s] of one revolution.
        start_angle: φ₀ [rad], the angle of x(0) seen from the center.
        clockwise: Direction of travel.
        normal: The plane's normal, shape (3,), for a 3-D center (default the z axis).
    """

    period: float  # a circle is always periodic

    def __init__(
        self,
        center: Sequence[float],
        radius: float,
        period: float = 1.0,
        start_angle: float = 0.0,
        clockwise: bool = False,
        normal: Sequence[float] | None = None,
    ):
        self.center = _checks.vector("center", center)
        if self.center.size not in (2, 3):
            raise InvalidProblemError(f"center must have 2 or 3 coordinates, got {self.center.size}")
        if self.center.size == 2:
            if normal is not None:
                raise InvalidProblemError("normal is only for a circle in 3-D")
            e1, e2 = np.array([1.0, 0.0]), np.array([0.0, 1.0])
        else:
            nv = _checks.direction("normal", (0.0, 0.0, 1.0) if normal is None else normal, 3)[0]
            ref = np.array([1.0, 0.0, 0.0]) if abs(nv[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
            e1 = ref - (ref @ nv) * nv
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(nv, e1)
            self.normal = _checks.frozen(nv)
        self.radius = _checks.scalar("radius", radius, minimum=0, strict=True)
        period = _checks.scalar("period", period, minimum=0, strict=True)
        self.start_angle = _checks.scalar("start_angle", start_angle)
        self.clockwise = bool(clockwise)
        sign = -1.0 if clockwise else 1.0
        c, r, a0 = self.center, self.radius, self.start_angle

        def position(t):
            a = a0 + sign * 2 * np.pi * t / period
            return ca.DM(c) + r * ca.cos(a) * ca.DM(e1) + r * ca.sin(a) * ca.DM(e2)

        super().__init__(position, period=period, name="circle")

    def __repr__(self) -> str:
        return (
            f"Circle(center={self.center.tolist()}, radius={self.radius}, period={self.period}, "
            f"start_angle={self.start_angle}, clockwise={self.clockwise})"
        )


class PoseTask(Task):
    r"""A position-and-orientation task (m = 6) for a spatial robot.

    The desired end-effector position p_d(t) comes from a position task (a :class:`Task` of
    dimension 3, e.g. a 3-D :class:`Circle`) and the desired orientation R_d(t) from a callable
    returning a 3×3 rotation matrix (a CasADi expression of t, or a constant array). The task
    rate is the twist :math:`\dot x = [\dot p_d;\ \omega_d]` with
    :math:`[\omega_d]_\times = \dot R_d R_d^T` (base frame), which the geometric Jacobian
    :math:`J = [J_p;\ J_\omega]` maps to joint rates.

    Args:
        position: The position task, dimension 3.
        rotation: R_d(t): a callable of a CasADi ``SX`` scalar t, or a constant (3, 3) array.
        name: A label for reports.
    """

    def __init__(self, position: Task, rotation, name: str = "pose"):
        if not isinstance(position, Task) or position.dim != 3:
            raise InvalidProblemError("PoseTask needs a 3-D position task (e.g. a Circle with a 3-D center)")
        t = ca.SX.sym("t")
        if callable(rotation):
            try:
                R = ca.SX(rotation(t))
            except Exception as e:  # the user's expression: report what failed
                raise InvalidProblemError(
                    f"rotation(t) failed on a CasADi symbol or is not a 3x3 expression: {e}"
                ) from e
        else:
            try:
                R0 = np.asarray(rotation, dtype=float)
            except (TypeError, ValueError) as e:
                raise InvalidProblemError(
                    f"rotation must be a 3x3 array of numbers, got {rotation!r:.60}"
                ) from e
            if R0.shape != (3, 3):
                raise InvalidProblemError(f"rotation must be 3x3, got shape {R0.shape}")
            R = ca.SX(ca.DM(R0))
        if R.shape != (3, 3):
            raise InvalidProblemError(f"rotation(t) must be 3x3, got shape {R.shape}")
        Rt0 = np.array(ca.Function("R0", [t], [R])(0.0))
        if not np.all(np.isfinite(Rt0)):
            raise InvalidProblemError(f"rotation(t) must be finite, got R(0) = {Rt0.tolist()}")
        if np.abs(Rt0 @ Rt0.T - np.eye(3)).max() > 1e-9 or np.linalg.det(Rt0) < 0:
            raise InvalidProblemError("rotation(t) must be a rotation matrix (orthonormal, det = +1)")
        self.translation = position
        #: R_d(t) as a CasADi Function of t (3, 3).
        self.rotation_function = ca.Function("R", [t], [R], ["t"], ["R"])
        omega = vee(ca.jacobian(ca.vec(R), t).reshape((3, 3)) @ R.T)
        self._x = position.position_function
        self._xdot = ca.Function(
            "xdot", [t], [ca.vertcat(position.velocity_function(t), omega)], ["t"], ["xdot"]
        )
        self.dim = 6
        self.period = position.period
        self.name = name

    has_orientation = True

    @overload
    def rotation(self, t: ca.SX) -> ca.SX: ...
    @overload
    def rotation(self, t: ca.MX) -> ca.MX: ...
    @overload
    def rotation(self, t: float) -> np.ndarray: ...
    def rotation(self, t):
        """R_d(t), shape (3, 3) (numbers, or CasADi for a symbol)."""
        if isinstance(t, (ca.SX, ca.MX)):
            return self.rotation_function(t)
        return np.array(self.rotation_function(float(t)), dtype=float)

    def __repr__(self) -> str:
        return f"PoseTask(position={self.translation!r}, name={self.name!r})"


class AxisTask(Task):
    r"""A position task with one tool axis held along a direction (m = 5), for a spatial robot.

    The tool point follows the 3-D path p_d(t) and the tool axis
    :math:`a(θ) = R(θ)\,a_{ee}` (``axis`` in the end-effector frame) stays along the unit
    direction d(t); the rotation about the axis is free. On a 6-dof arm that leaves one degree
    of redundancy (n − m = 1): the rotation of an axisymmetric tool (welding, gluing, milling,
    spraying) about its axis.

    **The two axis rows.** They are written in a frame of the plane normal to the axis,
    :math:`T(a) = [t_1(a)^T; t_2(a)^T]` (2×3, orthonormal rows normal to a): the frame
    :math:`(b_1, b_2)` normal to a reference direction :math:`d_0` (``reference``), carried to
    a by the smallest rotation that takes :math:`d_0` to a,
    :math:`R = I + [v]_\times + [v]_\times^2/(1 + c)`, :math:`v = d_0 \times a`,
    :math:`c = d_0 \cdot a`. It depends on a alone and is smooth except at :math:`a = -d_0`.
    Then, with the geometric Jacobian :math:`[J_p; J_\omega]`,

    - the task Jacobian is :math:`J = [J_p;\ T(a(θ))\,J_\omega]` (5 × n, a function of θ), the
      angular velocity's part normal to the axis: the rotation about the axis is in null(J);
    - the task rate is :math:`\dot x = [\dot p_d;\ T(d)\,(d \times \dot d)]` (a function of t):
      where the axis is on d, its angular velocity normal to it is :math:`d \times \dot d`;
    - the task error (:func:`~redres.task_kinematics`) is
      :math:`[p_d - p;\ 2\,T(d)\,(a \times d)/(1 + a \cdot d)]`, whose axis part has norm
      :math:`2\tan(φ/2)`, φ the angle between a and d: zero only when the axis is on d (no
      spurious zero at φ = π, where it grows without bound instead), and of derivative
      :math:`-J` there.

    A smooth error of two components on the sphere of directions must vanish twice or blow up
    somewhere; this one blows up at the direction opposite to d(t). The verdict's ``axis``
    check measures φ itself.

    Args:
        path: The tool point's path, a 3-D :class:`Task` (e.g. a :class:`Circle` with a 3-D
            center or a :class:`~redres.PathTask`).
        axis: The tool axis in the end-effector frame, shape (3,), nonzero (normalized).
        direction: d(t) in the base frame: a constant shape (3,) vector, or a callable of a
            CasADi ``SX`` scalar t returning one; nonzero, normalized here.
        reference: The frame's reference direction :math:`d_0`, shape (3,); default d(0), or,
            for a periodic ``path``, of 64 directions d(t) over one period the one that keeps
            every d(t) farthest from :math:`-d_0`. Only the opposite direction is singular, so
            the default serves any d(t) that stays within ~150° of it.
        name: A label for reports.

    Raises:
        InvalidProblemError: ``path`` is not a 3-D task, ``axis`` or d(0) is zero, d(t) is not a
            3-vector, or a direction d(t) on one period is within 1e-6 of −``reference``.
    """

    has_axis = True

    def __init__(
        self, path: Task, axis=(0.0, 0.0, 1.0), direction=(0.0, 0.0, 1.0), reference=None, name: str = "axis"
    ):
        if not isinstance(path, Task) or path.dim != 3 or getattr(path, "has_axis", False):
            raise InvalidProblemError("AxisTask needs a 3-D position task (e.g. a Circle with a 3-D center)")
        a = _checks.direction("axis", axis, 3)[0]
        t = ca.SX.sym("t")
        d = _direction_expression(direction, t)
        self.direction_function = ca.Function("d", [t], [d], ["t"], ["d"])
        #: The tool axis in the end-effector frame, unit, shape (3,).
        self.axis = a
        d0 = self._reference(reference, path.period)
        #: The reference direction d₀ of the axis rows' frame, unit, shape (3,).
        self.reference = _checks.frozen(d0)
        self.translation = path
        ddot = ca.jacobian(d, t)
        self._x = path.position_function
        self._xdot = ca.Function(
            "xdot",
            [t],
            [ca.vertcat(path.velocity_function(t), self.tangent_frame(d) @ ca.cross(d, ddot))],
            ["t"],
            ["xdot"],
        )
        self.dim = 5
        self.period = path.period
        self.name = name

    def _reference(self, reference, period) -> np.ndarray:
        if reference is not None:
            d0 = np.array(_checks.direction("reference", reference, 3)[0])
        ts = np.linspace(0.0, period, 64, endpoint=False) if period else np.zeros(1)
        D = np.array(self.direction_function.map(ts.size)(ts[None, :]), float).T  # (64, 3)
        if reference is None:
            d0 = D[int(np.argmax((D @ D.T).min(axis=1)))]  # the sample farthest from every -d(t)
        worst = float((D @ d0).min())
        if worst < -1 + 1e-6:
            raise InvalidProblemError(
                f"the direction d(t) turns opposite to the frame's reference {np.round(d0, 6).tolist()} "
                f"(d·d0 = {worst:.6g}); give AxisTask(reference=...) a direction that every d(t) stays "
                "well clear of the opposite of"
            )
        return d0

    def tangent_frame(self, a):
        r"""T(a): two orthonormal rows normal to the unit vector a (2×3 CasADi expression).

        The frame normal to :attr:`reference` carried to a by the smallest rotation (see the
        class docstring); singular only at a = −reference (kept finite there by a guard of
        1e-12 on 1 + a·d₀).
        """
        d0 = ca.DM(self.reference)
        b = np.linalg.svd(np.eye(3) - np.outer(self.reference, self.reference))[0][:, :2]
        if np.linalg.det(np.column_stack([b, self.reference])) < 0:
            b = b[:, ::-1]
        v, c = ca.cross(d0, a), ca.dot(d0, a)
        K = ca.skew(v)
        R = ca.SX.eye(3) + K + (K @ K) / ca.fmax(1 + c, 1e-12)
        return (R @ ca.DM(b)).T

    def direction(self, t):
        """d(t), unit, shape (3,) (numbers, or CasADi for a symbol)."""
        if isinstance(t, (ca.SX, ca.MX)):
            return self.direction_function(t)
        return np.array(self.direction_function(float(t)), dtype=float).reshape(-1)

    def fingerprint(self) -> str:
        """A content hash of everything that changes results: p_d(t), ẋ(t), d(t), the axis, period."""
        return function_hash(
            self._x, self._xdot, self.direction_function, self.axis, self.reference, self.period, "AxisTask"
        )

    def __repr__(self) -> str:
        return f"AxisTask(path={self.translation!r}, axis={self.axis.tolist()}, name={self.name!r})"


def _direction_expression(direction, t: ca.SX) -> ca.SX:
    """AxisTask's ``direction=`` as a unit 3-vector expression of t."""
    if callable(direction):
        try:
            d = ca.SX(direction(t))
        except Exception as e:  # the user's expression: report what failed
            raise InvalidProblemError(
                f"direction(t) failed on a CasADi symbol or is not a 3-vector: {e}"
            ) from e
    else:
        d = ca.SX(ca.DM(_checks.vector("direction", direction, 3)))
    if d.numel() != 3:
        raise InvalidProblemError(f"direction(t) must be a 3-vector, got shape {d.shape}")
    d = ca.vec(d)
    d0 = np.array(ca.Function("d0", [t], [d])(0.0), float).ravel()
    if not np.all(np.isfinite(d0)) or not np.linalg.norm(d0) > 0:
        raise InvalidProblemError(f"direction(t) must be a finite nonzero 3-vector, got d(0) = {d0.tolist()}")
    return d / ca.norm_2(d)
