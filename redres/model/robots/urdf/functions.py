"""What :meth:`SerialChain.from_urdf <redres.SerialChain.from_urdf>` is made of: the CasADi
Functions of a URDF chain (its named points, end-effector transform and geometric Jacobian), the
aliases of its points, an optional fixed tool, and the capsules of its links."""

from __future__ import annotations

import warnings
from typing import NamedTuple

import casadi as ca
import numpy as np

from .... import _checks
from ....exceptions import InvalidProblemError
from ...world.capsule import Capsule
from ..frames import frame_jacobian, rigid_transform
from .chain import Chain
from .collision import chain_volumes
from .elements import rpy_matrix
from .reader import URDF

__all__ = ["ChainFunctions", "chain_functions", "tool_transform", "urdf_limits"]


class ChainFunctions(NamedTuple):
    """The pieces of a chain read from a URDF.

    Attributes:
        points: θ -> the named points: ``joint1`` … ``joint{n}``, ``flange`` (with a tool),
            ``ee``, then each capsule's ``<name>_capsule_a`` and ``_b``.
        transform: θ -> the 4×4 tool (end-effector) frame.
        jacobian: θ -> [J_p; J_ω] (6, n) of ``ee``, in closed form.
        aliases: The URDF's joint and link names of points, ``{alias: point}``.
        volume_points: The capsule ends among the points.
        capsules: The link capsules.
        skipped: The links whose mesh geometry got no capsule (``collision=True``).
    """

    points: ca.Function
    transform: ca.Function
    jacobian: ca.Function
    aliases: dict[str, str]
    volume_points: frozenset[str]
    capsules: tuple[Capsule, ...]
    skipped: tuple[str, ...]


def chain_functions(
    model: URDF, chain: Chain, tool=None, collision=False, package_dirs=None
) -> ChainFunctions:
    """The Functions, aliases and capsules of ``chain`` (see :meth:`SerialChain.from_urdf`).

    With ``collision=True``, the links whose mesh geometry gets no capsule are named in one
    warning.

    Raises:
        InvalidProblemError: ``tool`` is not a rigid transform, or ``collision`` is not False,
            True or "mesh".
    """
    tool_T = None if tool is None else tool_transform(tool)
    if not (collision is False or collision is True or collision == "mesh"):
        raise InvalidProblemError(f"collision must be False, True or 'mesh', got {collision!r}")
    volumes, skipped = chain_volumes(model, chain, collision, package_dirs) if collision else ([], [])
    if skipped:
        warnings.warn(
            f"collision=True reads primitives only: {len(skipped)} link(s) with mesh collision "
            f"geometry are left without (some of) their volume: {', '.join(skipped)} "
            "(collision='mesh' fits capsules to the meshes)",
            stacklevel=3,  # the caller of SerialChain.from_urdf
        )
    th = ca.SX.sym("theta", chain.n)
    frames, T_flange = chain.frames(th)
    T = T_flange if tool_T is None else T_flange @ ca.DM(tool_T)
    flange = [] if tool_T is None else ["flange"]
    names = [f"joint{i + 1}" for i in range(chain.n)] + flange + ["ee"]
    outputs: list[ca.SX | ca.DM] = []  # the link frames before the first joint are numbers (DM)
    outputs += [F[:3, 3] for F in frames] + ([T_flange[:3, 3]] if flange else []) + [T[:3, 3]]
    capsules: list[Capsule] = []
    ends: list[str] = []
    link_T = chain.link_frames(th) if volumes else {}
    for v in volumes:
        F = link_T[v.frame]
        pair = (f"{v.name}_capsule_a", f"{v.name}_capsule_b")
        capsules.append(Capsule(v.name, pair, v.radius))
        ends += pair
        outputs += [F[:3, :3] @ ca.DM(p) + F[:3, 3] for p in (v.a, v.b)]
    points = ca.Function("urdf_points", [th], [ca.SX(x) for x in outputs], ["theta"], names + ends)
    # joint i's axis in the root frame: its frame's rotation times its (unit) <axis>
    axes = [
        F[:3, :3] @ ca.DM(j.axis / np.linalg.norm(j.axis)) for F, j in zip(frames, chain.movable, strict=True)
    ]
    prismatic = [j.type == "prismatic" for j in chain.movable]
    jacobian = frame_jacobian(th, axes, [F[:3, 3] for F in frames], T[:3, 3], prismatic)
    at_link = flange[0] if flange else "ee"  # the end-effector link's origin
    aliases = {j.name: names[i] for i, j in enumerate(chain.movable)}
    aliases.update({link: at_link if i is None else names[i] for link, i in chain.link_points().items()})
    return ChainFunctions(
        points,
        ca.Function("ee_transform", [th], [T], ["theta"], ["T"]),
        jacobian,
        aliases,
        frozenset(ends),
        tuple(capsules),
        tuple(skipped),
    )


def urdf_limits(given, lo: np.ndarray, hi: np.ndarray):
    """``from_urdf``'s ``joint_limits=`` / ``velocity_limits=``: the given ones (False: none), or
    the URDF's ``(lo, hi)``: each joint keeps what it has (±inf: no limit on that side), None if
    no joint has any."""
    if given is not None:
        return None if given is False else given
    return None if np.isinf(lo).all() and np.isinf(hi).all() else (lo, hi)


def tool_transform(tool) -> np.ndarray:
    """``from_urdf(tool=...)``: a 4×4 rigid transform, or an ``(xyz, rpy)`` pair (URDF's <origin>:
    R = R_z(yaw) R_y(pitch) R_x(roll)), as a 4×4 array."""
    if isinstance(tool, (tuple, list)) and len(tool) == 2 and all(np.size(p) == 3 for p in tool):
        T = np.eye(4)
        T[:3, :3] = rpy_matrix(_checks.vector("tool rpy", tool[1], 3))
        T[:3, 3] = _checks.vector("tool xyz", tool[0], 3)
        return T
    return rigid_transform("tool", tool)
