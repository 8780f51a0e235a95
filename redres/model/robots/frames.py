"""Joint frames of a spatial chain: rigid transforms checked, and the geometric Jacobian of a point
from the joints' axes and origins (closed form, O(n); :class:`~redres.SerialChain` from DH
parameters and from a URDF)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...exceptions import InvalidProblemError

__all__ = ["frame_jacobian", "rigid_transform"]


def frame_jacobian(th: ca.SX, axes, origins, p: ca.SX, prismatic) -> ca.Function:
    """θ -> [J_p; J_ω] (6, n) of the point p from the joint axes z_i and origins o_i (root frame).

    Revolute joint i: J_p[:, i] = z_i × (p − o_i), J_ω[:, i] = z_i; prismatic: z_i and 0.
    """
    cols = [
        ca.vertcat(z, ca.SX.zeros(3)) if pr else ca.vertcat(ca.cross(z, p - o), z)
        for z, o, pr in zip(axes, origins, prismatic, strict=True)
    ]
    return ca.Function("geometric_jacobian", [th], [ca.horzcat(*cols)], ["theta"], ["J"])


def rigid_transform(name: str, value) -> np.ndarray:
    """A finite 4×4 rigid transform (``base=``, ``tool=``), else InvalidProblemError."""
    try:
        T = np.array(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidProblemError(f"{name} must be a 4x4 array of numbers, got {value!r:.60}") from e
    if T.shape != (4, 4):
        raise InvalidProblemError(f"{name} must be a 4x4 homogeneous transform, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise InvalidProblemError(f"{name} must be finite, got {T.tolist()}")
    R = T[:3, :3]
    if np.abs(R @ R.T - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0 or np.any(T[3] != [0, 0, 0, 1]):
        raise InvalidProblemError(
            f"{name} must be a rigid transform: an orthonormal rotation block with det +1 and last row "
            f"[0, 0, 0, 1], got {T.tolist()}"
        )
    return T
