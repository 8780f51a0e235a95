"""Robots: kinematics only, as CasADi functions of the joint angles.

A :class:`Robot` knows its joint count ``n``, optional default joint and joint-velocity
limits, and the positions of *named points* (every joint origin and the end effector) as a
CasADi :class:`~casadi.Function` of θ. Calling it on a CasADi ``SX`` symbol gives the symbolic
expressions the :class:`~redres.Model` is built from; calling it on numbers gives numbers.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from .. import _checks
from .._io import atomic_write
from ..exceptions import InvalidProblemError, UnknownPointError
from . import urdf
from .kinematics import frame_jacobian, function_hash
from .urdf_chain import chain_functions, rigid_transform, urdf_limits
from .volumes import Capsule

__all__ = ["PlanarArm", "Robot", "SerialChain"]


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
        self._revolute = _revolute_joints(revolute, self.n, (points,))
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


def _revolute_joints(given, n: int, functions) -> np.ndarray:
    """``revolute=`` as a read-only bool array (n,): the joints over which every output of
    ``functions`` repeats after a turn of 2π (at two poses), or the given ones, checked."""
    at = lambda th: np.concatenate([np.array(x, float).ravel() for f in functions for x in f.call([th])])
    periodic = np.ones(n, bool)
    for theta in np.random.default_rng(0).uniform(-np.pi, np.pi, (2, n)):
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


def _numeric(value, theta, matrix: bool = False):
    if isinstance(theta, (ca.SX, ca.MX)):
        return value
    a = np.array(value, dtype=float)
    return a if matrix else a.reshape(-1)


class PlanarArm(Robot):
    r"""A planar serial arm of revolute joints with relative joint angles.

    The origin of joint ``i`` is the point ``joint{i}`` (``joint1`` is the base); the end of
    link ``i`` is also called ``link{i}_end`` (so ``link{i}_end`` is ``joint{i+1}`` and the end
    of the last link is ``ee``). With absolute link angles :math:`\varphi_i = \sum_{j\le i}\theta_j`,

    .. math:: p_i = b + \sum_{j \le i} l_j\,[\cos\varphi_j,\ \sin\varphi_j]^T.

    Args:
        link_lengths: Link lengths [length units], shape (n,), n >= 2, each > 0.
        base: Position of the base (joint 1) in the plane, shape (2,).
        joint_limits: Default ``(lower, upper)`` joint limits [rad], or None.
        velocity_limits: Default ``(lower, upper)`` joint-velocity limits [rad/s], or None.
        name: A label for reports.
    """

    def __init__(
        self,
        link_lengths: Sequence[float] | np.ndarray,
        base: Sequence[float] = (0.0, 0.0),
        joint_limits=None,
        velocity_limits=None,
        name: str = "planar arm",
    ):
        lengths = _checks.vector("link_lengths", link_lengths)
        if lengths.size < 2:
            raise InvalidProblemError(f"a planar arm needs at least 2 links, got {lengths.size}")
        if np.any(lengths <= 0):
            raise InvalidProblemError(f"link_lengths must all be > 0, got {lengths.tolist()}")
        self.link_lengths = lengths
        self.base = _checks.vector("base", base, 2)
        n = lengths.size
        th = ca.SX.sym("theta", n)
        phi = ca.cumsum(th)
        pts = [ca.SX(self.base)]
        for i in range(n):
            pts.append(pts[-1] + lengths[i] * ca.vertcat(ca.cos(phi[i]), ca.sin(phi[i])))
        names = [f"joint{i + 1}" for i in range(n)] + ["ee"]
        fun = ca.Function("planar_points", [th], pts, ["theta"], names)
        aliases = {f"link{i + 1}_end": names[i + 1] for i in range(n)}
        super().__init__(fun, "ee", joint_limits, velocity_limits, aliases, name, revolute=True)
        # ∂p_ee/∂θ_i = Σ_{j >= i} l_j [−sin φ_j, cos φ_j]: a reverse cumulative sum, O(n)
        cols = [lengths[j] * ca.vertcat(-ca.sin(phi[j]), ca.cos(phi[j])) for j in range(n)]
        for j in reversed(range(n - 1)):
            cols[j] = cols[j] + cols[j + 1]
        self._geometric = ca.Function("planar_jacobian", [th], [ca.horzcat(*cols)], ["theta"], ["J"])

    @property
    def reach(self) -> float:
        """The largest distance of the end effector from the base [length units]."""
        return float(self.link_lengths.sum())

    @property
    def workspace_radii(self) -> tuple[float, float]:
        """Inner and outer radius of the reachable annulus around the base [length units]."""
        return max(0.0, float(2 * self.link_lengths.max() - self.reach)), self.reach

    def __repr__(self) -> str:
        return f"PlanarArm(link_lengths={self.link_lengths.tolist()})"


def _rot_z(q):
    c, s = ca.cos(q), ca.sin(q)
    z = ca.SX(0)
    return ca.vertcat(
        ca.horzcat(c, -s, z, z), ca.horzcat(s, c, z, z), ca.horzcat(z, z, 1, z), ca.horzcat(z, z, z, 1)
    )


def _rot_x(q: float) -> ca.DM:
    c, s = np.cos(q), np.sin(q)
    return ca.DM([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1]])


def _trans(x: float, y: float, z: float) -> ca.DM:
    return ca.DM([[1, 0, 0, x], [0, 1, 0, y], [0, 0, 1, z], [0, 0, 0, 1]])


def _np(T) -> np.ndarray:
    return np.array(ca.DM(T), dtype=float)


def _origin(T: np.ndarray) -> str:
    """A URDF <origin> of a 4×4 transform (rpy: R = Rz(yaw) Ry(pitch) Rx(roll))."""
    R, p = T[:3, :3], T[:3, 3]
    rpy = (np.arctan2(R[2, 1], R[2, 2]), np.arcsin(-np.clip(R[2, 0], -1, 1)), np.arctan2(R[1, 0], R[0, 0]))
    fmt = lambda v: " ".join(repr(float(x)) for x in v)
    return f'<origin xyz="{fmt(p)}" rpy="{fmt(rpy)}"/>'


class SerialChain(Robot):
    """A spatial serial chain of revolute (and, from a URDF, prismatic) joints.

    Build it with :meth:`from_dh` or :meth:`from_urdf`. Its points are the joint origins
    ``joint1`` ... ``joint{n}`` (on each joint's axis) and the end effector ``ee``, in 3-D;
    ``link{i}_end`` names the origin of joint i+1 (and ``ee`` for the last link). ``revolute``
    is as for :class:`Robot` (the default checks the end-effector transform too).
    """

    def __init__(
        self,
        points: ca.Function,
        transform: ca.Function,
        joint_limits=None,
        velocity_limits=None,
        name: str = "serial chain",
        jacobian: ca.Function | None = None,
        revolute=None,
    ):
        n = int(points.size1_in(0))
        aliases = {f"link{i + 1}_end": (f"joint{i + 2}" if i + 1 < n else "ee") for i in range(n)}
        revolute = _revolute_joints(revolute, n, (points, transform))
        super().__init__(points, "ee", joint_limits, velocity_limits, aliases, name, revolute=revolute)
        self._transform = transform
        if jacobian is not None and (jacobian.n_in() != 1 or jacobian.size_out(0) != (6, n)):
            raise InvalidProblemError(f"jacobian must map theta ({n},) to [J_p; J_w] of shape (6, {n})")
        self._geometric = jacobian  # θ -> [J_p; J_ω] (6, n), or None: autodiff of the kinematics

    def transform(self, theta) -> np.ndarray:
        """The end-effector pose as a 4×4 homogeneous transform in the base frame."""
        return np.array(self._transform(np.asarray(theta, float)), dtype=float)

    def rotation(self, theta):
        """End-effector orientation R(θ), shape (3, 3) (numbers, or CasADi for a symbol)."""
        T = self._transform(theta)
        return T[:3, :3] if isinstance(theta, (ca.SX, ca.MX)) else np.array(T, dtype=float)[:3, :3]

    @classmethod
    def from_dh(
        cls,
        a,
        d,
        alpha,
        offset=None,
        convention: str = "standard",
        tool_d: float = 0.0,
        base=None,
        joint_limits=None,
        velocity_limits=None,
        name: str = "DH chain",
    ) -> SerialChain:
        """A revolute chain from Denavit–Hartenberg parameters.

        Args:
            a: Link lengths a_i [m], shape (n,).
            d: Link offsets d_i [m], shape (n,).
            alpha: Link twists α_i [rad], shape (n,).
            offset: Joint-angle offsets [rad], shape (n,) (θ_i + offset_i enters the transform).
            convention: ``"standard"`` (T_i = Rz(θ) Tz(d) Tx(a) Rx(α); joint i sits at the origin
                of frame i−1) or ``"modified"`` (Craig: T_i = Rx(α_{i−1}) Tx(a_{i−1}) Rz(θ) Tz(d);
                joint i sits at the origin of frame i, the convention of Franka's Panda data).
            tool_d: A flange offset along the last z axis [m].
            base: A 4×4 homogeneous base transform (finite, rotation block orthonormal with
                det +1, last row [0, 0, 0, 1]), default identity.
            joint_limits: ``(lower, upper)`` [rad].
            velocity_limits: ``(lower, upper)`` [rad/s].
            name: A label for reports.
        """
        a, d, alpha = (_checks.vector(k, v) for k, v in (("a", a), ("d", d), ("alpha", alpha)))
        n = a.size
        if d.size != n or alpha.size != n:
            raise InvalidProblemError(
                f"a, d and alpha must have one length, got {a.size}, {d.size}, {alpha.size}"
            )
        if n < 2:
            raise InvalidProblemError(f"a chain needs at least 2 joints, got {n}")
        offset = np.zeros(n) if offset is None else _checks.vector("offset", offset, n)
        if convention not in ("standard", "modified"):
            raise InvalidProblemError(f"unknown convention {convention!r}; choose one of: standard, modified")
        tool_d = _checks.scalar("tool_d", tool_d)
        base = np.eye(4) if base is None else rigid_transform("base", base)
        th = ca.SX.sym("theta", n)
        T = ca.SX(ca.DM(base))
        origins, axes = [], []
        for i in range(n):
            if convention == "standard":
                origins.append(T[:3, 3])
                axes.append(T[:3, 2])
                T = T @ _rot_z(th[i] + offset[i]) @ _trans(a[i], 0, d[i]) @ _rot_x(alpha[i])
            else:
                T = T @ _rot_x(alpha[i]) @ _trans(a[i], 0, 0) @ _rot_z(th[i] + offset[i]) @ _trans(0, 0, d[i])
                origins.append(T[:3, 3])
                axes.append(T[:3, 2])
        T = T @ _trans(0, 0, tool_d)
        names = [f"joint{i + 1}" for i in range(n)] + ["ee"]
        pts = ca.Function("chain_points", [th], [*origins, T[:3, 3]], ["theta"], names)
        chain = cls(
            pts,
            ca.Function("ee_transform", [th], [T], ["theta"], ["T"]),
            joint_limits,
            velocity_limits,
            name,
            jacobian=frame_jacobian(th, axes, origins, T[:3, 3], [False] * n),
            revolute=True,
        )
        dh = {
            "a": a,
            "d": d,
            "alpha": alpha,
            "offset": offset,
            "convention": convention,
            "tool_d": float(tool_d),
            "base": base,
        }
        object.__setattr__(chain, "dh", dh)  # part of the chain as made (it is sealed)
        return chain

    def to_urdf(self, path, name: str = "redres_chain") -> Path:
        """Write a chain made by :meth:`from_dh` as a URDF file (kinematics only).

        Links ``link0`` (base) ... ``link{n}`` and ``ee``; joints ``joint1`` ... ``joint{n}``
        (revolute about z) and a fixed ``ee_joint``. Limits are written where the chain has them.
        """
        dh = getattr(self, "dh", None)
        if dh is None:
            raise InvalidProblemError("to_urdf needs a chain made by SerialChain.from_dh")
        n = self.n
        fixed = []  # the fixed transform in front of joint i's rotation, and after the last one
        for i in range(n):
            if dh["convention"] == "standard":
                prev = (
                    np.eye(4)
                    if i == 0
                    else _np(
                        _rot_z(ca.DM(dh["offset"][i - 1]))
                        @ _trans(dh["a"][i - 1], 0, dh["d"][i - 1])
                        @ _rot_x(dh["alpha"][i - 1])
                    )
                )
                fixed.append(dh["base"] @ prev if i == 0 else prev)
            else:
                f = _np(
                    _rot_x(dh["alpha"][i])
                    @ _trans(dh["a"][i], 0, 0)
                    @ _rot_z(ca.DM(dh["offset"][i]))
                    @ _trans(0, 0, dh["d"][i])
                )
                fixed.append(dh["base"] @ f if i == 0 else f)
        if dh["convention"] == "standard":
            last = _np(
                _rot_z(ca.DM(dh["offset"][-1]))
                @ _trans(dh["a"][-1], 0, dh["d"][-1])
                @ _rot_x(dh["alpha"][-1])
            )
        else:
            last = np.eye(4)
        last = last @ _np(_trans(0, 0, dh["tool_d"]))
        lines = ['<?xml version="1.0"?>', f'<robot name="{name}">']
        lines += [f'  <link name="link{i}"/>' for i in range(n + 1)] + ['  <link name="ee"/>']
        for i in range(n):
            lim = ""
            if self.joint_limits is not None:
                vel = 10.0 if self.velocity_limits is None else float(self.velocity_limits[1][i])
                lo, hi = float(self.joint_limits[0][i]), float(self.joint_limits[1][i])
                lim = f'<limit lower="{lo!r}" upper="{hi!r}" effort="100" velocity="{vel!r}"/>'
            lines.append(
                f'  <joint name="joint{i + 1}" type="revolute"><parent link="link{i}"/>'
                f'<child link="link{i + 1}"/>{_origin(fixed[i])}<axis xyz="0 0 1"/>{lim}</joint>'
            )
        lines.append(
            f'  <joint name="ee_joint" type="fixed"><parent link="link{n}"/><child link="ee"/>'
            f"{_origin(last)}</joint>"
        )
        lines.append("</robot>")
        text = ("\n".join(lines) + "\n").encode()
        return atomic_write(path, lambda f: f.write(text))

    @classmethod
    def from_urdf(
        cls,
        path_or_xml,
        joints: Sequence[str] | None = None,
        end_effector: str | None = None,
        root: str | None = None,
        joint_limits=None,
        velocity_limits=None,
        name: str | None = None,
        *,
        tool=None,
        collision: bool | str = False,
        package_dirs=None,
    ) -> SerialChain:
        """A chain from a URDF as shipped, read by :mod:`redres.urdf` (no extra dependency).

        Only the ``<link>`` and ``<joint>`` elements of ``<robot>`` are read (``<transmission>``,
        ``<ros2_control>``, ``<gazebo>`` are ignored); fixed joints are folded into constant
        transforms. The points are ``joint1`` ... ``joint{n}`` (each movable joint's frame
        origin, on its axis), ``flange`` (the ``end_effector`` link's origin, with a ``tool``)
        and ``ee`` (the tool point: the ``end_effector`` link's origin, or the tool's); the names
        of the movable joints, of their child links, of the end-effector link, and of links
        fixed to one of these with no translation, are aliases of those points (unless the name
        is already a point name). With ``collision`` the capsules' ends follow (see below).

        Args:
            path_or_xml: A URDF file path, or the URDF as an XML string (first non-blank ``<``).
            joints: The movable joints from ``root`` to ``end_effector`` in order, as a check;
                None takes them all (a list that leaves one out is refused).
            end_effector: The link whose frame is the end effector (required).
            root: The base link, whose frame positions are in; default the URDF's root link.
            joint_limits: ``(lower, upper)`` [rad; m for prismatic joints], or False for none;
                None takes each joint's ``<limit lower upper>``: each joint keeps what it has,
                with -inf / +inf for a side it has no limit on (a continuous joint, a
                ``<limit>`` with only effort and velocity, no ``<limit>``); None (no joint
                limits at all) if no joint of the chain has any.
            velocity_limits: ``(lower, upper)`` [rad/s; m/s], or False for none; None takes
                ``∓`` each joint's ``<limit velocity>``, ``∓inf`` for a joint without one, by
                the same rule.
            name: A label; default the URDF's robot name.
            tool: A fixed tool transform after the ``end_effector`` frame: a 4×4 homogeneous
                transform (the tool frame in the end-effector link's frame [m]), or an
                ``(xyz, rpy)`` pair as in a URDF ``<origin>``. The task point ``ee``, the
                orientation (:meth:`transform`) and the Jacobian are then the tool's, as with
                :meth:`from_dh`'s ``tool_d`` (``tool=np.eye(4)`` with ``[2, 3] = d``).
            collision: False (no volumes), True (capsules from the ``<collision>`` primitives:
                sphere, cylinder, capsule, box; a link with mesh geometry gets none, named in
                one warning) or ``"mesh"`` (meshes too, each fitted by
                :func:`redres.model.collision.fit_capsule`: needs the ``collision`` extra).
                See :mod:`redres.model.collision` for which links are read. Each capsule ``c``
                adds the points ``<c>_capsule_a`` and ``<c>_capsule_b`` (its core's ends, fixed
                in its link's frame) after the others, and the robot's :attr:`capsules` (the
                default link volumes of a :class:`~redres.Problem`, which then keeps them apart
                by self-collision).
            package_dirs: Folders holding the packages of ``package://`` mesh paths (a folder or
                a list), searched before the URDF file's own folders
                (:func:`redres.model.collision.mesh_path`).

        Returns:
            The chain; its attribute ``urdf`` is the :class:`redres.urdf.Chain` it was built from,
            and its :attr:`~Robot.joint_names` are the chain's movable joints.

        Raises:
            UnknownPointError: ``end_effector`` or ``root`` is not a link of the URDF.
            InvalidProblemError: the chain has a floating, planar or mimic joint, ``joints`` is
                not its movable joints in order (the message lists them), ``tool`` is not a
                rigid transform, or ``collision`` is not False, True or "mesh".
            FileFormatError: the URDF (or a collision element or mesh) is malformed.
            FileAccessError: ``path_or_xml`` is a path that does not exist, a folder, or
                unreadable, or a mesh file is not found.
            MissingDependencyError: ``collision="mesh"`` without ``trimesh``.
        """
        model = urdf.load(path_or_xml)
        if not end_effector:
            raise InvalidProblemError(
                f"from_urdf needs end_effector=, a link name; the URDF has: {', '.join(model.links)}"
            )
        chain = model.chain(end_effector, joints, root)
        f = chain_functions(model, chain, tool, collision, package_dirs)
        robot = cls(
            f.points,
            f.transform,
            urdf_limits(joint_limits, *chain.position_limits()),
            urdf_limits(velocity_limits, *chain.velocity_limits()),
            name or model.name or "urdf chain",
            jacobian=f.jacobian,
            revolute=[j.type != "prismatic" for j in chain.movable],
        )
        taken = set(robot.point_names)
        robot._aliases.update({k: v for k, v in f.aliases.items() if k not in taken})
        robot._joint_names = tuple(j.name for j in chain.movable)
        robot._volume_points = f.volume_points
        object.__setattr__(robot, "capsules", f.capsules)
        object.__setattr__(robot, "urdf", chain)  # part of the robot as made (it is sealed)
        return robot
