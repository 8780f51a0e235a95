"""Rotations of tasks: unit quaternions (w, x, y, z) for path orientations, from and to rotation
matrices (validated), and the vector :func:`vee` of a skew-symmetric matrix."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ...exceptions import InvalidProblemError

__all__ = ["matrix_to_quaternion", "orientations_to_quaternions", "quaternion_to_matrix", "vee"]


def matrix_to_quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix (Shepperd's method)."""
    tr = np.trace(R)
    i = int(np.argmax([tr, R[0, 0], R[1, 1], R[2, 2]]))
    if i == 0:
        w = np.sqrt(1 + tr) / 2
        q = [w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)]
    else:
        j, k = (i % 3) + 1, ((i + 1) % 3) + 1  # cyclic (i, j, k) among 1..3
        a = np.sqrt(1 + 2 * R[i - 1, i - 1] - tr) / 2
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (R[k - 1, j - 1] - R[j - 1, k - 1]) / (4 * a)
        q[i] = a
        q[j] = (R[j - 1, i - 1] + R[i - 1, j - 1]) / (4 * a)
        q[k] = (R[k - 1, i - 1] + R[i - 1, k - 1]) / (4 * a)
    quaternion = np.array(q)
    return quaternion / np.linalg.norm(quaternion)


def quaternion_to_matrix(q):
    """R(q) for a nonzero quaternion (w, x, y, z), normalized inside (SX or numpy)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    n2 = w * w + x * x + y * y + z * z
    rows = [
        [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
    ]
    if isinstance(w, ca.SX):
        return ca.vertcat(*[ca.horzcat(*r) for r in rows]) / n2
    return np.array(rows, dtype=float) / n2


def orientations_to_quaternions(value, K: int) -> np.ndarray:
    """Validated orientations: (K, 3, 3) rotation matrices or (K, 4) quaternions -> (K, 4) unit."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidProblemError(f"orientations must be an array of numbers: {e}") from e
    if a.shape == (K, 3, 3):
        if not np.all(np.isfinite(a)):
            raise InvalidProblemError("orientations must be finite (no NaN or inf)")
        for i, R in enumerate(a):
            if np.abs(R @ R.T - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
                raise InvalidProblemError(
                    f"orientations[{i}] is not a rotation matrix (orthonormal, det = +1)"
                )
        return np.array([matrix_to_quaternion(R) for R in a])
    if a.shape == (K, 4):
        if not np.all(np.isfinite(a)):
            raise InvalidProblemError("orientations must be finite (no NaN or inf)")
        norms = np.linalg.norm(a, axis=1)
        if np.any(norms < 1e-12):
            i = int(np.argmin(norms))
            raise InvalidProblemError(f"orientations[{i}] is a zero quaternion; give (w, x, y, z) of norm 1")
        return a / norms[:, None]
    raise InvalidProblemError(
        f"orientations must have shape ({K}, 3, 3) (rotation matrices) or ({K}, 4) "
        f"(quaternions w, x, y, z), one per waypoint; got shape {a.shape}"
    )


def vee(S):
    """The vector (3,) of a skew-symmetric 3×3 matrix ``S`` (CasADi or numpy)."""
    if isinstance(S, np.ndarray):
        return np.array([S[2, 1], S[0, 2], S[1, 0]])
    return ca.vertcat(S[2, 1], S[0, 2], S[1, 0])
