"""A serial chain through a URDF's tree: its joints from a root link to an end-effector link, and
their frames as CasADi expressions of the joint positions (:meth:`URDF.chain
<redres.model.robots.urdf.reader.URDF.chain>` makes one)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TypeVar, overload

import casadi as ca
import numpy as np

from ....exceptions import InvalidProblemError
from .elements import Joint

__all__ = ["Chain"]

#: A CasADi symbol type: the frames of a symbolic θ are expressions of its type.
_Symbol = TypeVar("_Symbol", ca.SX, ca.MX)


@dataclass(frozen=True)
class Chain:
    """A serial chain of a URDF: its joints from the root link to the end-effector link.

    Attributes:
        root: The base link; positions are in its frame.
        end_effector: The end-effector link.
        path: Every joint from ``root`` to ``end_effector``, fixed ones included.
        movable: The movable joints of ``path`` (θ's order), n >= 1.
    """

    root: str
    end_effector: str
    path: tuple[Joint, ...]
    movable: tuple[Joint, ...]

    @property
    def n(self) -> int:
        """The number of movable joints."""
        return len(self.movable)

    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` [rad or m], shape (n,) each; ``∓inf`` where a joint has none."""
        lo = [-np.inf if j.lower is None else j.lower for j in self.movable]
        hi = [np.inf if j.upper is None else j.upper for j in self.movable]
        return np.array(lo, float), np.array(hi, float)

    def velocity_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """``(-v, v)`` [rad/s or m/s], shape (n,) each; ``∓inf`` where a joint has none."""
        v = np.array([np.inf if j.velocity is None else j.velocity for j in self.movable], float)
        return -v, v

    @overload
    def frames(self, theta: _Symbol) -> tuple[list[_Symbol], _Symbol]: ...
    @overload
    def frames(self, theta: ca.DM | np.ndarray | Sequence[float]) -> tuple[list[ca.DM], ca.DM]: ...
    def frames(self, theta):
        """The joint frames and the end-effector frame in the root frame.

        Fixed joints are folded into constant transforms (computed in floating point once).

        Args:
            theta: Joint positions [rad or m], shape (n,): a CasADi symbol or numbers.

        Returns:
            ``(joint_frames, T)``: the 4×4 frame of each movable joint (its child link, after
            the joint's motion) and the 4×4 end-effector frame, as CasADi expressions (or DM).
        """
        T = None  # the symbolic part so far (None: identity)
        C = np.eye(4)  # the constant transform since the last movable joint
        k = 0
        frames = []
        for j in self.path:
            C = C @ j.origin
            if not j.movable:
                continue
            M = _motion(j, theta[k])
            T = (ca.DM(C) if T is None else T @ ca.DM(C)) @ M
            C = np.eye(4)
            frames.append(T)
            k += 1
        if T is None:  # refused when the chain is made
            raise InvalidProblemError("a chain without a movable joint has no frames")
        T_ee = T @ ca.DM(C) if not np.array_equal(C, np.eye(4)) else T
        return frames, T_ee

    @overload
    def link_frames(self, theta: _Symbol) -> dict[str, _Symbol | ca.DM]: ...
    @overload
    def link_frames(self, theta: ca.DM | np.ndarray | Sequence[float]) -> dict[str, ca.DM]: ...
    def link_frames(self, theta):
        """The frame of every link of the chain in the root frame, ``{link: 4×4}``, root first.

        ``theta``: joint positions [rad or m], shape (n,); CasADi expressions out (DM before the
        first movable joint).
        """
        T = ca.DM.eye(4)
        out = {self.root: T}
        k = 0
        for j in self.path:
            T = T @ ca.DM(j.origin)
            if j.movable:
                T = T @ _motion(j, theta[k])
                k += 1
            out[j.child] = T
        return out

    def link_points(self) -> dict[str, int | None]:
        """The links of the chain that sit at a joint frame's origin, ``{link: i}``.

        ``i`` is the index of the movable joint (0-based) whose frame origin the link's origin
        is, and None for the end-effector link. The child link of a movable joint is at that
        joint; a link attached by a fixed joint with a zero translation is where its parent is;
        other links (and the root) are at no point and are left out.
        """
        out: dict[str, int | None] = {}
        at: int | None = -1  # -1: not at a point (the root's origin is not a point)
        k = 0
        for j in self.path:
            if j.movable:
                at = k
                k += 1
            elif not np.array_equal(j.origin[:3, 3], np.zeros(3)):
                at = -1
            if at != -1:
                out[j.child] = at
        out[self.end_effector] = None
        return out


def _motion(j: Joint, q):
    """The joint's motion transform, 4×4 CasADi expression in q."""
    a = j.axis / np.linalg.norm(j.axis)
    if j.type == "prismatic":
        return ca.vertcat(ca.horzcat(ca.DM.eye(3), ca.DM(a) * q), ca.DM([[0.0, 0.0, 0.0, 1.0]]))
    c, s = ca.cos(q), ca.sin(q)
    A = np.outer(a, a)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    R = ca.DM(A) + c * ca.DM(np.eye(3) - A) + s * ca.DM(K)  # Rodrigues; exact for a = ±e_i
    return ca.vertcat(ca.horzcat(R, ca.DM.zeros(3, 1)), ca.DM([[0.0, 0.0, 0.0, 1.0]]))
