"""The spatial serial chain: a :class:`SerialChain` from Denavit–Hartenberg parameters or a URDF
file, and written back to one."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from ... import _checks
from ..._io import atomic_write
from ...exceptions import InvalidProblemError
from . import urdf
from .frames import frame_jacobian, rigid_transform
from .robot import Robot, revolute_joints

__all__ = ["SerialChain"]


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

    Attributes:
        urdf_file: The URDF file a :meth:`from_urdf` chain was read from; None for a chain from
            DH parameters or from URDF text.
        package_dirs: The ``package_dirs`` given to :meth:`from_urdf` (where its meshes are
            found), as a tuple of paths; () when none were given.
        disabled_collisions: The link pairs its SRDF disables (``from_urdf(srdf=...)``), each a
            frozenset of two link names: the self-collision rule leaves out the capsule pairs
            named so (:func:`redres.model.world.self_collision.self_collision_pairs`).
    """

    urdf_file: Path | None = None
    package_dirs: tuple[Path, ...] = ()
    disabled_collisions: frozenset[frozenset[str]] = frozenset()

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
        revolute = revolute_joints(revolute, n, (points, transform))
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
        srdf: str | os.PathLike | None = None,
    ) -> SerialChain:
        """A chain from a URDF as shipped, read by :mod:`redres.model.robots.urdf` (no extra dependency).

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
                :func:`redres.model.robots.urdf.collision.fit_capsule`: needs the ``collision`` extra).
                See :mod:`redres.model.robots.urdf.collision` for which links are read. Each capsule ``c``
                adds the points ``<c>_capsule_a`` and ``<c>_capsule_b`` (its core's ends, fixed
                in its link's frame) after the others, and the robot's :attr:`capsules` (the
                default link volumes of a :class:`~redres.Problem`, which then keeps them apart
                by self-collision).
            package_dirs: Folders holding the packages of ``package://`` mesh paths (a folder or
                a list), searched before the URDF file's own folders
                (:func:`redres.model.robots.urdf.collision.mesh_path`).
            srdf: The robot's SRDF (MoveIt's semantic description), or None: the link pairs its
                ``<disable_collisions>`` name (adjacent, never or always in contact) are left out
                of the self-collision pairs (:attr:`disabled_collisions`).

        Returns:
            The chain; its attribute ``urdf`` is the :class:`redres.model.robots.urdf.Chain` it was
            built from (``urdf_file`` and ``package_dirs`` where it and its meshes are), and its
            :attr:`~Robot.joint_names` are the chain's movable joints.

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
        disabled = frozenset() if srdf is None else urdf.disabled_pairs(srdf)
        model = urdf.load(path_or_xml)
        if not end_effector:
            raise InvalidProblemError(
                f"from_urdf needs end_effector=, a link name; the URDF has: {', '.join(model.links)}"
            )
        chain = model.chain(end_effector, joints, root)
        f = urdf.chain_functions(model, chain, tool, collision, package_dirs)
        robot = cls(
            f.points,
            f.transform,
            urdf.urdf_limits(joint_limits, *chain.position_limits()),
            urdf.urdf_limits(velocity_limits, *chain.velocity_limits()),
            name or model.name or "urdf chain",
            jacobian=f.jacobian,
            revolute=[j.type != "prismatic" for j in chain.movable],
        )
        taken = set(robot.point_names)
        robot._aliases = robot._aliases | {k: v for k, v in f.aliases.items() if k not in taken}
        robot._joint_names = tuple(j.name for j in chain.movable)
        robot._volume_points = f.volume_points
        object.__setattr__(robot, "capsules", f.capsules)
        object.__setattr__(robot, "urdf", chain)  # part of the robot as made (it is sealed)
        object.__setattr__(robot, "urdf_file", model.source)
        dirs = (
            []
            if package_dirs is None
            else [package_dirs]
            if isinstance(package_dirs, (str, os.PathLike))
            else package_dirs
        )
        object.__setattr__(robot, "package_dirs", tuple(Path(d) for d in dirs))
        object.__setattr__(robot, "disabled_collisions", disabled)
        return robot
