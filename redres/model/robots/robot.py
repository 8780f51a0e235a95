"""Robots: kinematics only, as CasADi functions of the joint angles.

A :class:`Robot` knows its joint count ``n``, optional default joint and joint-velocity
limits, and the positions of *named points* (every joint origin and the end effector) as a
CasADi :class:`~casadi.Function` of θ. Calling it on a CasADi ``SX`` symbol gives the symbolic
expressions the :class:`~redres.Model` is built from; calling it on numbers gives numbers.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ... import _checks
from ..._casadi import function_hash
from ...exceptions import InvalidProblemError, UnknownPointError
from ..world.capsule import Capsule

__all__ = ["Robot", "revolute_joints"]


class Robot(_checks.Sealed):
    """A kinematic chain with named points.

    A robot is fixed once made (assigning an attribute raises :class:`~redres.ImmutableError`).

    Args:
        points: A CasADi Function of θ (shape (n,)) with one output per named point, each
            a position of shape (dim,); its output names are the point names. One of them
            must be ``end_effector``.
        end_effector: The name of the point the task drives.
        joint_limits: Default ``(lower, upper)`` joint limits [rad], each shape (n,), or None.
        velocity_limits: Default ``(lower, upper)`` joint-velocity limits [rad/s], or None.
        aliases: Extra names for points, ``{alias: point_name}``.
        name: A label for reports.
        revolute: Which joints are revolute (θᵢ and θᵢ + 2π are one pose): a bool, or one bool
            per joint. Default: the joints whose turn by 2π leaves every point where it was
            (checked at two poses). A joint declared revolute must be such a joint.
    """

    def __init__(
        self,
        points: ca.Function,
        end_effector: str,
        joint_limits=None,
        velocity_limits=None,
        aliases: dict[str, str] | None = None,
        name: str = "robot",
        revolute=None,
    ):
        if points.n_in() != 1:
            raise InvalidProblemError(f"points must take one input (theta), takes {points.n_in()}")
        self.n = int(points.size1_in(0))
        self._revolute = revolute_joints(revolute, self.n, (points,))
        self._points = points
        self._names = tuple(points.name_out())
        self._aliases = dict(aliases or {})
        for _alias, target in self._aliases.items():
            if target not in self._names:
                raise UnknownPointError(target, self._names)
        if end_effector not in self._names:
            raise UnknownPointError(end_effector, self._names)
        self.end_effector = end_effector
        self.dim = int(points.size1_out(self._names.index(end_effector)))
        self.joint_limits = _checks.bounds("joint_limits", joint_limits, self.n)
        self.velocity_limits = _checks.bounds("velocity_limits", velocity_limits, self.n)
        self.name = name

    #: The robot's own joint names (set by :meth:`SerialChain.from_urdf`), or None.
    _joint_names: tuple[str, ...] | None = None
    #: The names of the points that are capsule ends (not part of the chain, see :meth:`points`).
    _volume_points: frozenset[str] = frozenset()
    #: The robot's link volumes (from a URDF's collision geometry), the default of
    #: ``Problem(capsules=...)``.
    capsules: tuple[Capsule, ...] = ()

    @property
    def joint_names(self) -> tuple[str, ...]:
        """One name per joint, in θ's order: the robot's own — the movable joints of the URDF a
        :meth:`SerialChain.from_urdf` robot was read from — else ``joint1`` … ``joint{n}`` (the
        names of the joints' points). The verdict, the constraint names, the plots, the IK
        messages and the trajectory files name joints by these."""
        return self._joint_names or tuple(f"joint{i + 1}" for i in range(self.n))

    @property
    def has_joint_names(self) -> bool:
        """Whether :attr:`joint_names` are the robot's own rather than ``joint1`` … ``joint{n}``."""
        return self._joint_names is not None

    @property
    def revolute(self) -> np.ndarray:
        """Which joints are revolute, shape (n,) bool, read-only: θᵢ and θᵢ + 2π are one pose, so
        such a joint's angle is wrapped, gridded over [−π, π] and compared modulo 2π; the others
        (prismatic joints [m]) are taken as they are."""
        return self._revolute

    @property
    def point_names(self) -> tuple[str, ...]:
        """Every name a point can be asked by, aliases included."""
        return self._names + tuple(self._aliases)

    def _index(self, name: str) -> int:
        name = self._aliases.get(name, name)
        if name not in self._names:
            raise UnknownPointError(name, self.point_names)
        return self._names.index(name)

    def point(self, name: str, theta):
        """Position of a named point.

        Args:
            name: A name in :attr:`point_names`.
            theta: Joint angles [rad], shape (n,): numbers or a CasADi symbol.

        Returns:
            The position, shape (dim,): a numpy array for numeric input, else a CasADi expression.
        """
        k = self._index(name)
        out = self._points(theta)
        out = out[k] if isinstance(out, (tuple, list)) else out
        return _numeric(out, theta)

    def points(self, theta, volumes: bool = False) -> dict[str, np.ndarray]:
        """Positions of the named points (aliases excluded), ``{name: (dim,)}``, in chain order.

        Args:
            theta: Joint angles [rad], shape (n,): numbers or a CasADi symbol.
            volumes: Also the ends of the link capsules (points ``<capsule>_capsule_a`` and
                ``_b`` of a :meth:`SerialChain.from_urdf` robot with ``collision=``); without
                them the points are the chain itself (its joints and end effector).
        """
        out = self._points(theta)
        out = out if isinstance(out, (tuple, list)) else [out]
        return {
            nm: _numeric(p, theta)
            for nm, p in zip(self._names, out, strict=True)
            if volumes or nm not in self._volume_points
        }

    @property
    def reach(self) -> float:
        """A length scale of the robot [length units]: the length of the chain through its points,
        in their order, at θ = 0 (for a serial chain, its reach from the first joint)."""
        pts = np.array([np.asarray(p, float).ravel() for p in self.points(np.zeros(self.n)).values()])
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) if len(pts) > 1 else 0.0

    def forward_kinematics(self, theta):
        """End-effector position f(θ), shape (dim,) (eq. 2)."""
        return self.point(self.end_effector, theta)

    def rotation(self, theta):
        """End-effector orientation R(θ), shape (3, 3), for robots that have one (else None)."""
        return None

    def jacobian(self, theta, point: str | None = None):
        """Jacobian ∂p/∂θ of a point (the end effector by default), shape (dim, n) (eq. 3).

        The end effector's is the closed form of :meth:`geometric_jacobian` where the robot has
        one (O(n) operations instead of autodiff through the kinematics; the same numbers).
        """
        name = self._aliases.get(point or self.end_effector, point or self.end_effector)
        cache = self.__dict__.setdefault("_jacobians", {})
        if name not in cache:  # built once per point
            th = ca.SX.sym("theta", self.n)
            J = self.geometric_jacobian(th) if name == self.end_effector else None
            J = ca.jacobian(self.point(name, th), th) if J is None else J[: self.dim, :]
            cache[name] = ca.Function("J", [th], [J])
        return _numeric(cache[name](theta), theta, matrix=True)

    def geometric_jacobian(self, theta, orientation: bool = False):
        """The end effector's Jacobian in closed form, or None if the robot has none.

        Robots built from joint frames (:class:`PlanarArm`, :class:`SerialChain`) have one:
        column i is ż of the end effector for a unit rate of joint i, from that joint's axis
        and origin (O(n) operations, no autodiff through the kinematics). A generic Robot (a
        points Function only) returns None; callers then differentiate f(θ).

        Args:
            theta: Joint angles [rad], shape (n,): numbers or a CasADi symbol.
            orientation: Also the angular rows J_ω (ω = J_ω θ̇, base frame), for robots with an
                orientation (:meth:`rotation`).

        Returns:
            J = ∂f/∂θ, shape (dim, n), or [J_p; J_ω], shape (6, n) with ``orientation``; a numpy
            array for numeric input. None without a closed form.
        """
        fun = getattr(self, "_geometric", None)
        if fun is None or (orientation and fun.size1_out(0) < self.dim + 3):
            return None
        J = fun(theta)
        return _numeric(J if orientation else J[: self.dim, :], theta, matrix=True)

    @property
    def points_function(self) -> ca.Function:
        """The positions of every named point as one CasADi Function ``theta -> (p_1, ...)``."""
        return self._points

    def fingerprint(self) -> str:
        """A content hash of everything that changes results.

        It covers the point positions and the end effector's orientation (as CasADi Functions,
        by content), the point names and aliases, and the default joint and rate limits.
        """
        lim = lambda b: None if b is None else (b[0], b[1])
        return function_hash(
            type(self).__name__,
            self._points,
            getattr(self, "_transform", None) or "no orientation",
            self.end_effector,
            sorted(self._aliases.items()),
            *(lim(self.joint_limits) or ("no joint limits",)),
            *(lim(self.velocity_limits) or ("no velocity limits",)),
            *(() if self._revolute.all() else ("revolute", self._revolute.tolist())),
        )

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, n={self.n}, dim={self.dim})"


def revolute_joints(given, n: int, functions) -> np.ndarray:
    """``revolute=`` as a read-only bool array (n,): the joints over which every output of
    ``functions`` repeats after a turn of 2π (at two poses), or the given ones, checked."""
    at = lambda th: np.concatenate([np.array(x, float).ravel() for f in functions for x in f.call([th])])
    periodic = np.ones(n, bool)
    for theta in _probe_poses(n):
        base = at(theta)
        tol = 1e-9 * max(1.0, float(np.abs(base).max(initial=0.0)))
        for i in np.flatnonzero(periodic):
            turned = theta.copy()
            turned[i] += 2 * np.pi
            periodic[i] = np.abs(at(turned) - base).max(initial=0.0) <= tol
    if given is None:
        return _checks.frozen(periodic)
    flags = np.broadcast_to(np.asarray(given), (n,)) if np.ndim(given) == 0 else np.asarray(given)
    if flags.shape != (n,) or flags.dtype != bool:
        raise InvalidProblemError(f"revolute must be a bool or {n} bools (one per joint), got {given!r}")
    wrong = np.flatnonzero(flags & ~periodic)
    if wrong.size:
        raise InvalidProblemError(
            f"joint(s) {', '.join(str(i + 1) for i in wrong)} are declared revolute, but a turn by 2π "
            "moves the robot's points: such a joint is not revolute (declare it revolute=False)"
        )
    return _checks.frozen(flags.copy())


def _probe_poses(n: int) -> np.ndarray:
    """Two generic poses in [−π, π)ⁿ, shape (2, n): a fixed low-discrepancy sequence (the
    fractional parts of a quadratic in k with irrational coefficients, equidistributed; numpy.random
    is not imported for it)."""
    k = np.arange(1, 2 * n + 1, dtype=float).reshape(2, n)
    return 2 * np.pi * np.modf(k * (np.sqrt(5) - 1) / 2 + np.sqrt(2) * k**2)[0] - np.pi


def _numeric(value, theta, matrix: bool = False):
    if isinstance(theta, (ca.SX, ca.MX)):
        return value
    a = np.array(value, dtype=float)
    return a if matrix else a.reshape(-1)
