"""The elements of a URDF as :mod:`redres.model.robots.urdf.reader` reads them: its joint types, the
:class:`Joint` and :class:`Collision` records, the ``rpy`` rotation, and the readers of one
``<joint>``, ``<origin>`` or ``<collision>`` element (each names the element it refuses)."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np

from ....exceptions import FileFormatError

__all__ = [
    "GEOMETRIES",
    "JOINT_TYPES",
    "MOVABLE",
    "Collision",
    "Joint",
    "child_element",
    "read_collision",
    "read_joint",
    "read_numbers",
    "read_origin",
    "rpy_matrix",
]

#: The joint types of URDF; a chain can have the first four (floating and planar are refused).
JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar")
MOVABLE = ("revolute", "continuous", "prismatic")
#: The collision geometries read, with their attributes: URDF's four and the ``<capsule radius
#: length>`` of SDF and ROS 2 (length: the cylindrical part, along z).
GEOMETRIES = {
    "sphere": ("radius",),
    "cylinder": ("radius", "length"),
    "capsule": ("radius", "length"),
    "box": ("size",),
    "mesh": ("filename", "scale"),
}


@dataclass(frozen=True)
class Collision:
    """One ``<collision>`` element of a link.

    Attributes:
        link: The link's name.
        kind: One of :data:`GEOMETRIES`.
        dims: ``(radius,)`` (sphere), ``(radius, length)`` (cylinder, capsule: along the
            geometry's z axis), ``(x, y, z)`` side lengths (box), or the ``scale`` (mesh) [m].
        origin: The geometry's frame in the link frame, 4×4 homogeneous transform [m].
        filename: A mesh's ``filename`` as written (e.g. ``package://...``), else None.
    """

    link: str
    kind: str
    dims: tuple[float, ...]
    origin: np.ndarray
    filename: str | None = None


@dataclass(frozen=True)
class Joint:
    """One ``<joint>`` of a URDF.

    Attributes:
        name: The joint's name.
        type: One of :data:`JOINT_TYPES`.
        parent: The parent link's name.
        child: The child link's name (the joint's frame is this link's frame).
        origin: The child frame in the parent frame at q = 0, 4×4 homogeneous transform [m].
        axis: The joint axis in the joint frame, shape (3,), as written (not normalized).
        lower: Lower position limit [rad or m], or None when there is none: no ``<limit>``, a
            ``<limit>`` without ``lower``, or a continuous joint (URDF says a continuous joint
            has no position limits; a ``lower`` written on one is ignored). URDF's default for
            a missing ``lower`` of a revolute joint is 0 (urdfdom follows it, locking the
            joint); here it is "no limit".
        upper: Upper position limit [rad or m], or None.
        velocity: Velocity limit [rad/s or m/s] (a magnitude), or None.
        mimic: The name of the joint this one mimics (``<mimic joint=...>``), or None.
    """

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    mimic: str | None = None

    @property
    def movable(self) -> bool:
        """Whether the joint has one degree of freedom (revolute, continuous or prismatic)."""
        return self.type in MOVABLE


def rpy_matrix(rpy) -> np.ndarray:
    """The rotation of a URDF ``rpy`` triple: :math:`R_z(y) R_y(p) R_x(r)`, shape (3, 3)."""
    r, p, y = (float(v) for v in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def read_joint(el: ET.Element, where: str) -> Joint:
    name = el.get("name")
    if not name:
        raise FileFormatError(f"{where}: a <joint> without a name")
    kind = el.get("type")
    if kind not in JOINT_TYPES:
        raise FileFormatError(
            f"{where}: joint {name!r} has type {kind!r}; URDF has: {', '.join(JOINT_TYPES)}"
        )
    ends: dict[str, str] = {}
    for tag in ("parent", "child"):
        sub = child_element(el, tag)
        link = None if sub is None else sub.get("link")
        if not link:
            raise FileFormatError(f"{where}: joint {name!r} has no <{tag} link=...>")
        ends[tag] = link
    what = f"{where}: joint {name!r}"
    origin = read_origin(el, what)
    ax = child_element(el, "axis")
    axis = read_numbers(None if ax is None else ax.get("xyz"), 3, (1.0, 0.0, 0.0), f"{what} axis")
    lower = upper = velocity = None
    lim = child_element(el, "limit")
    if lim is not None:
        lower, upper, velocity = (
            None
            if lim.get(key) is None
            else float(read_numbers(lim.get(key), 1, None, f"{what} limit {key}")[0])
            for key in ("lower", "upper", "velocity")
        )
        if kind == "continuous":  # URDF: a continuous joint has no position limits
            lower = upper = None
        if velocity is not None and velocity < 0:
            raise FileFormatError(f"{what} has a negative velocity limit {velocity}")
        if lower is not None and upper is not None and lower > upper:
            raise FileFormatError(f"{what} has lower limit {lower} > upper limit {upper}")
    mim = child_element(el, "mimic")
    mimic = None if mim is None else (mim.get("joint") or "?")
    return Joint(name, kind, ends["parent"], ends["child"], origin, axis, lower, upper, velocity, mimic)


def read_origin(el: ET.Element, what: str) -> np.ndarray:
    """The 4×4 transform of an element's ``<origin xyz rpy>`` (identity without one)."""
    origin = np.eye(4)
    o = child_element(el, "origin")
    if o is not None:
        origin[:3, :3] = rpy_matrix(read_numbers(o.get("rpy"), 3, (0.0, 0.0, 0.0), f"{what} origin rpy"))
        origin[:3, 3] = read_numbers(o.get("xyz"), 3, (0.0, 0.0, 0.0), f"{what} origin xyz")
    return origin


def read_collision(el: ET.Element, link: str, where: str) -> Collision:
    """One ``<collision>`` element: its geometry and ``<origin>``."""
    geometry = child_element(el, "geometry")
    shapes = [] if geometry is None else [g for g in geometry if isinstance(g.tag, str)]
    if len(shapes) != 1 or shapes[0].tag not in GEOMETRIES:
        found = ", ".join(f"<{g.tag}>" for g in shapes) or "nothing"
        raise FileFormatError(
            f"{where}: a <collision> must hold one <geometry> with one of "
            f"{', '.join(f'<{k}>' for k in GEOMETRIES)}; found {found}"
        )
    g, origin = shapes[0], read_origin(el, f"{where}: <collision>")
    what = f"{where}: <collision> <{g.tag}>"
    if g.tag == "mesh":
        if not g.get("filename"):
            raise FileFormatError(f"{what} has no filename")
        scale = read_numbers(g.get("scale"), 3, (1.0, 1.0, 1.0), f"{what} scale")
        return Collision(link, "mesh", tuple(float(v) for v in scale), origin, g.get("filename"))
    keys, sizes = GEOMETRIES[g.tag], 3 if g.tag == "box" else 1
    given = all(g.get(k) is not None for k in keys)
    dims = (
        np.concatenate([read_numbers(g.get(k), sizes, None, f"{what} {k}") for k in keys]) if given else None
    )
    if dims is None or np.any(dims < 0):
        raise FileFormatError(
            f"{what} needs {', '.join(GEOMETRIES[g.tag])} >= 0, got "
            + " ".join(f'{k}="{g.get(k)}"' for k in GEOMETRIES[g.tag])
        )
    return Collision(link, g.tag, tuple(float(v) for v in dims), origin)


def child_element(el: ET.Element, tag: str) -> ET.Element | None:
    for sub in el:
        if sub.tag == tag:
            return sub
    return None


def read_numbers(text: str | None, size: int, default, what: str) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    try:
        a = np.array([float(v) for v in text.split()], dtype=float)
    except ValueError as e:
        raise FileFormatError(f"{what} must be {size} number(s), got {text!r}") from e
    if a.size != size or not np.all(np.isfinite(a)):
        raise FileFormatError(f"{what} must be {size} finite number(s), got {text!r}")
    return a
