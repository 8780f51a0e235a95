"""Tasks: the desired end-effector path x(t) and its rate ẋ(t) as CasADi functions of t."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from .. import _checks
from ..exceptions import InvalidProblemError
from .kinematics import function_hash, vee

__all__ = ["Circle", "PoseTask", "Task"]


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
        if self.has_orientation:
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
            nv = _checks.vector("normal", (0.0, 0.0, 1.0) if normal is None else normal, 3)
            if np.linalg.norm(nv) == 0:
                raise InvalidProblemError("normal must not be zero")
            nv = nv / np.linalg.norm(nv)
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

    def rotation(self, t) -> np.ndarray:
        """R_d(t), shape (3, 3)."""
        if isinstance(t, (ca.SX, ca.MX)):
            return self.rotation_function(t)
        return np.array(self.rotation_function(float(t)), dtype=float)

    def __repr__(self) -> str:
        return f"PoseTask(position={self.translation!r}, name={self.name!r})"
