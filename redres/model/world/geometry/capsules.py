"""The capsule that encloses a URDF collision primitive (numpy)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TypeVar

import numpy as np

from ....exceptions import InvalidProblemError
from .distances import checked_numbers
from .exact import ROTATION_TOLERANCE

__all__ = ["enclosing_capsule"]

# ---------------------------------------------------------------------------------------------
# Enclosing capsules of URDF collision primitives (numpy)

_DIMS = {"sphere": ("radius",), "cylinder": ("radius", "length"), "capsule": ("radius", "length")}


#: A radius and half-length: numbers, or arrays of them.
_Size = TypeVar("_Size", float, np.ndarray)


def _capsule_volume(radius: _Size, half_length: _Size) -> _Size:
    return np.pi * radius**2 * 2 * half_length + 4 / 3 * np.pi * radius**3


def _tightest_capsule(rho: float, half: float) -> tuple[float, float]:
    r"""The smallest-volume capsule on the axis of a prism of radius ``rho``, half-length ``half``.

    The prism (a cylinder, or a box whose cross-section has half-diagonal ``rho``) is inside the
    capsule of half-length ℓ and radius R exactly when its rim reaches the end caps:
    ``R² ≥ rho² + u²`` with ``u = half − ℓ ∈ [0, half]``. The volume
    ``V(u) = 2π(rho² + u²)(half − u) + 4/3 π (rho² + u²)^{3/2}`` has ``V′(u) = 2π g(u)``,
    ``g(u) = 2 half u − 3u² − rho² + 2u sqrt(rho² + u²)``, and squaring ``g = 0`` gives the quartic
    ``5u⁴ − 12 half u³ + (2 rho² + 4 half²) u² − 4 rho² half u + rho⁴ = 0``; the minimum of V is at
    one of its real roots in [0, half] or at an end.

    Returns:
        ``(half_length, radius)`` of the capsule.
    """
    scale = max(rho, half)
    if not scale > 0:
        return float(half), float(rho)
    r, h = rho / scale, half / scale  # the same shape at size 1: the roots neither over- nor underflow
    roots = np.roots([5.0, -12 * h, 2 * r**2 + 4 * h**2, -4 * r**2 * h, r**4])
    real = roots.real[np.abs(roots.imag) <= 1e-9]
    u = np.concatenate([[0.0, h], np.clip(real, 0.0, h)])
    radius = np.sqrt(r**2 + u**2)
    best = int(np.argmin(_capsule_volume(radius, h - u)))
    return float((h - u[best]) * scale), float(radius[best] * scale)


def enclosing_capsule(
    kind: str, dims: Sequence[float], origin: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, float]:
    """The capsule enclosing a URDF collision primitive, in the link frame.

    - ``"sphere"``, dims ``(radius,)``: the zero-length capsule at its center.
    - ``"capsule"``, dims ``(radius, length)`` (length of the cylindrical part, along local z):
      itself, endpoints ``±length/2`` along z.
    - ``"cylinder"``, dims ``(radius, length)`` along local z: the smallest-volume capsule on the
      cylinder's axis that encloses it. That is not the capsule of the cylinder's radius with
      endpoints at ``±length/2``: a slightly larger radius lets the end caps come in (for radius
      0.05 and length 0.4, radius 0.0503 and endpoints at ±0.195), and a squat cylinder (length
      at most 2 radius/√3) is enclosed best by its circumscribed sphere (a zero-length capsule).
    - ``"box"``, dims ``(x, y, z)`` (side lengths): for each of the three box axes, the
      smallest-volume capsule on that axis through the center (radius at least the half-diagonal
      of the cross-section, end caps reaching the corners), and of the three the smallest: on
      the longest axis (the first of equal ones). A cube gets a short capsule, smaller than its
      circumscribed sphere.

    The fit for a cylinder or box is exact (a quartic's roots, see the source), it encloses the
    primitive, and it touches it at its rim or corners. It is the smallest among the capsules on
    the primitive's axes through its center, not necessarily the smallest capsule of any
    orientation.

    Args:
        kind: ``"sphere"``, ``"cylinder"``, ``"capsule"`` or ``"box"``.
        dims: The URDF dimensions, as listed above [length units], each >= 0.
        origin: The 4×4 homogeneous transform link-from-primitive (URDF ``<origin>``); ``None``
            for the identity.

    Returns:
        ``(p0, p1, radius)``: the core's endpoints in the link frame, shape (3,) each [length
        units], and the radius [length units].

    Raises:
        InvalidProblemError: An unknown kind, wrong or negative dims, or an origin that is not a
            rigid transform.
    """
    name = "enclosing_capsule"
    if kind not in (*_DIMS, "box"):
        raise InvalidProblemError(f"{name}: kind must be sphere, cylinder, capsule or box, got {kind!r}")
    labels = _DIMS.get(kind, ("x", "y", "z"))
    size = checked_numbers(name, "dims", dims).reshape(-1)
    if size.size != len(labels) or np.any(size < 0):
        raise InvalidProblemError(f"{name}: a {kind} needs dims {labels}, each >= 0, got {size.tolist()}")
    transform = np.eye(4) if origin is None else checked_numbers(name, "origin", origin)
    if transform.shape != (4, 4):
        raise InvalidProblemError(f"{name}: origin must be a 4x4 transform, got shape {transform.shape}")
    rot = transform[:3, :3]
    rigid = np.allclose(rot.T @ rot, np.eye(3), rtol=0, atol=ROTATION_TOLERANCE)
    if not rigid or not np.allclose(transform[3], [0, 0, 0, 1], rtol=0, atol=0):
        raise InvalidProblemError(f"{name}: origin must be a rigid transform, got {transform.tolist()}")
    axis = 2
    if kind == "sphere":
        half, radius = 0.0, float(size[0])
    elif kind == "capsule":
        half, radius = float(size[1]) / 2, float(size[0])
    elif kind == "cylinder":
        half, radius = _tightest_capsule(float(size[0]), float(size[1]) / 2)
    else:
        h = size / 2
        fits = [_tightest_capsule(float(np.hypot(*np.delete(h, k))), float(h[k])) for k in range(3)]
        unit = max(float(h.max()), np.finfo(float).tiny)  # volumes compared at size 1: no overflow
        axis = int(np.argmin([_capsule_volume(r / unit, ell / unit) for ell, r in fits]))
        half, radius = fits[axis]
    direction = np.zeros(3)
    direction[axis] = half
    p0 = rot @ -direction + transform[:3, 3]
    p1 = rot @ direction + transform[:3, 3]
    return p0, p1, radius
