"""The planar arm: revolute joints in the plane, relative joint angles."""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from ... import _checks
from ...exceptions import InvalidProblemError
from .robot import Robot

__all__ = ["PlanarArm"]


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
