"""Tasks: the desired end-effector path x(t) and its rate ẋ(t) as CasADi functions of t."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from . import _checks
from .exceptions import InvalidProblemError

__all__ = ["Circle", "Task"]


class Task:
    """A desired end-effector path.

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
        x = ca.SX(x) if not isinstance(x, ca.SX) else x
        if x.size2() != 1:
            x = ca.vec(x)
        if x.numel() < 1:
            raise InvalidProblemError("task position(t) must have at least one component")
        self.dim = int(x.size1())
        self._x = ca.Function("x", [t], [x], ["t"], ["x"])
        self._xdot = ca.Function("xdot", [t], [ca.jacobian(x, t)], ["t"], ["xdot"])
        self.period = None if period is None else _checks.scalar("period", period, minimum=0, strict=True)
        self.name = name

    def position(self, t):
        """x(t): shape (m,) for a scalar t, (len(t), m) for an array of times."""
        return self._eval(self._x, t)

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
    r"""A circle traced at constant speed in the plane.

    .. math:: x(t) = c + r\,[\cos\varphi(t),\ \sin\varphi(t)]^T,\quad
              \varphi(t) = \varphi_0 \pm 2\pi t / T

    (``+`` counter-clockwise). The paper's task (eq. 36), x(t) = (3 − cos 2πt, −sin 2πt), is
    ``Circle(center=(3, 0), radius=1, period=1, start_angle=π)``.

    Args:
        center: Center c, shape (2,) [length units].
        radius: Radius r > 0 [length units].
        period: Time T > 0 [s] of one revolution.
        start_angle: φ₀ [rad], the angle of x(0) seen from the center.
        clockwise: Direction of travel.
    """

    def __init__(
        self,
        center: Sequence[float],
        radius: float,
        period: float = 1.0,
        start_angle: float = 0.0,
        clockwise: bool = False,
    ):
        self.center = _checks.vector("center", center, 2)
        self.radius = _checks.scalar("radius", radius, minimum=0, strict=True)
        period = _checks.scalar("period", period, minimum=0, strict=True)
        self.start_angle = _checks.scalar("start_angle", start_angle)
        self.clockwise = bool(clockwise)
        sign = -1.0 if clockwise else 1.0
        c, r, a0 = self.center, self.radius, self.start_angle

        def position(t):
            a = a0 + sign * 2 * np.pi * t / period
            return ca.vertcat(c[0] + r * ca.cos(a), c[1] + r * ca.sin(a))

        super().__init__(position, period=period, name="circle")

    def __repr__(self) -> str:
        return (
            f"Circle(center={self.center.tolist()}, radius={self.radius}, period={self.period}, "
            f"start_angle={self.start_angle}, clockwise={self.clockwise})"
        )
