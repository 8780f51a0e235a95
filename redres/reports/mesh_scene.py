"""A URDF arm's collision geometry as pinocchio loads it, placed at the poses of the redres robot
(:class:`MeshScene`), the redres obstacles as coal shapes (:func:`obstacle_shape`), and which link
a capsule belongs to (:func:`capsule_link`): what :mod:`redres.reports.meshes` measures with.

pinocchio and coal (the ``robots`` extra) are imported on first use. Lengths are in metres.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import (
    FileAccessError,
    FileFormatError,
    InvalidProblemError,
    MissingDependencyError,
)
from ..model.robots.urdf.collision import attached_links
from ..model.robots.urdf.reader import load
from ..model.world import BallObstacle, BoxObstacle, CapsuleObstacle, CylinderObstacle, HalfSpaceObstacle

__all__ = ["GEOMETRIES", "MeshScene", "capsule_link", "obstacle_shape"]

#: What ``geometry=`` measures: the meshes as loaded, or their convex hulls.
GEOMETRIES = ("mesh", "convex")


def _imports():
    """``(pinocchio, coal)``, or MissingDependencyError naming the ``robots`` extra."""
    try:
        import pinocchio
    except ImportError as e:
        raise MissingDependencyError("check_meshes", "pinocchio", "robots") from e
    try:
        import coal
    except ImportError as e:  # pinocchio >= 3.4 brings coal; an older one hpp-fcl
        raise MissingDependencyError("check_meshes", "coal", "robots") from e
    return pinocchio, coal


@lru_cache(maxsize=8)
def _load(urdf: str, dirs: tuple[str, ...], stamp: float):
    """pinocchio's model and collision GeometryModel of a URDF (cached by path, folders and mtime)."""
    pin, _ = _imports()
    try:
        model = pin.buildModelFromUrdf(urdf)
        geometry = pin.buildGeomFromUrdf(model, urdf, pin.GeometryType.COLLISION, package_dirs=list(dirs))
    except (ValueError, RuntimeError, OSError) as e:  # pinocchio raises ValueError for a missing mesh
        raise FileFormatError(f"{urdf}: pinocchio could not load its collision geometry: {e}") from e
    return model, geometry


class MeshScene:
    """A URDF arm's collision geometry as pinocchio loads it, placed at poses θ of the redres robot.

    Everything is in the frame of the chain's root link (where the robot's points are), lengths in
    metres. Joints of the URDF outside the chain (fingers, another arm) stay at pinocchio's
    neutral configuration.

    Args:
        robot: A :meth:`SerialChain.from_urdf <redres.SerialChain.from_urdf>` robot.
        urdf: The URDF file; default the one the robot was read from.
        package_dirs: Folders holding the packages of ``package://`` meshes (a folder or a list);
            default the robot's, then the URDF's own folder and those above it.

    Attributes:
        urdf: The URDF file.
        chain_links: The chain's links, root to end effector, each followed by the links fixed to it.
        links: The chain's links that have collision geometry, root to end effector (links fixed
            to a chain link included, as for the capsules).
        all_links: Every link of the URDF with collision geometry (fingers too).

    Raises:
        InvalidProblemError: The robot is not from a URDF, or was read from URDF text and no
            ``urdf=`` is given, or a chain joint is not a joint of the URDF.
        MissingDependencyError: pinocchio or coal is not installed (the ``robots`` extra).
        FileFormatError: pinocchio cannot load the URDF's collision geometry.
    """

    def __init__(self, robot, urdf: str | os.PathLike | None = None, package_dirs=None):
        chain = getattr(robot, "urdf", None)
        if chain is None or not hasattr(chain, "movable"):
            raise InvalidProblemError(
                f"check_meshes measures a robot read from a URDF (SerialChain.from_urdf); "
                f"{robot!r} is not one"
            )
        path = urdf if urdf is not None else getattr(robot, "urdf_file", None)
        if path is None:
            raise InvalidProblemError(
                f"{robot.name}: the robot was read from URDF text; pass urdf= the URDF file (its "
                "meshes are found from it)"
            )
        path = Path(path).resolve()
        if not path.is_file():
            raise FileAccessError(f"no URDF file {path}")
        given = getattr(robot, "package_dirs", ()) if package_dirs is None else package_dirs
        given = [given] if isinstance(given, (str, os.PathLike)) else list(given)
        dirs = tuple(str(Path(d)) for d in [*given, *path.parents])
        self.pin, self.coal = _imports()
        self.model, self.geometry = _load(str(path), dirs, path.stat().st_mtime)
        self.urdf = path
        self.data = self.model.createData()
        self.geometry_data = self.pin.GeometryData(self.geometry)
        self._q = []
        for name in robot.joint_names:
            if not self.model.existJointName(name):
                raise InvalidProblemError(
                    f"{path.name}: the chain's joint {name!r} is not a joint of the URDF"
                )
            joint = self.model.joints[self.model.getJointId(name)]
            self._q.append((joint.idx_q, joint.nq))
        self.n = len(self._q)
        link_of = [self.model.frames[g.parentFrame].name for g in self.geometry.geometryObjects]
        self._geoms: dict[str, list[int]] = {}
        for i, link in enumerate(link_of):
            self._geoms.setdefault(link, []).append(i)
        self.all_links = tuple(self._geoms)
        ordered = [link for link, _, _ in attached_links(load(path), chain)]
        self.chain_links = tuple(ordered)
        self.links = tuple(k for k in ordered if k in self._geoms)
        self.root = chain.root
        q0 = self.pin.neutral(self.model)
        self.pin.framesForwardKinematics(self.model, self.data, q0)
        root = self.data.oMf[self.model.getFrameId(self.root)]
        self._root_inv = np.linalg.inv(root.homogeneous)
        self._hulls: list[Any] | None = None
        self._request = self.coal.DistanceRequest()

    # -- placing ----------------------------------------------------------------------------
    def configuration(self, theta) -> np.ndarray:
        """pinocchio's configuration q of the robot's joint positions θ (others neutral): a
        continuous joint is (cos θ, sin θ) there."""
        q = self.pin.neutral(self.model)
        for (i, nq), th in zip(self._q, np.asarray(theta, float).reshape(-1), strict=True):
            if nq == 2:
                q[i], q[i + 1] = math.cos(th), math.sin(th)
            else:
                q[i] = th
        return q

    def placements(self, theta) -> np.ndarray:
        """Each collision geometry's placement at θ in the root frame, shape (geometries, 4, 4)."""
        self.pin.forwardKinematics(self.model, self.data, self.configuration(theta))
        self.pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data)
        return np.array([self._root_inv @ M.homogeneous for M in self.geometry_data.oMg])

    def geometries(self, link: str) -> list[int]:
        """The indices of a link's collision geometries (pinocchio's order)."""
        if link not in self._geoms:
            raise InvalidProblemError(
                f"{self.urdf.name}: link {link!r} has no collision geometry; those that do: "
                f"{', '.join(self.all_links)}"
            )
        return self._geoms[link]

    def vertices(self, link: str, theta) -> np.ndarray:
        """Points of a link's collision geometry at θ in the root frame [m], shape (k, 3): a mesh's
        vertices, a box's corners, points on a sphere's, cylinder's or capsule's surface."""
        M = self.placements(theta)
        out = []
        for i in self.geometries(link):
            P = _shape_points(self.geometry.geometryObjects[i].geometry)
            out.append(P @ M[i][:3, :3].T + M[i][:3, 3])
        return np.vstack(out)

    def hull(self, i: int):
        """Geometry i as a convex coal shape: a mesh's convex hull, a primitive itself."""
        if self._hulls is None:
            self._hulls = [None] * len(self.geometry.geometryObjects)
        if self._hulls[i] is None:
            g = self.geometry.geometryObjects[i].geometry
            if isinstance(g, self.coal.BVHModelBase):
                if g.convex is None:
                    g.buildConvexRepresentation(False)
                self._hulls[i] = g.convex
            else:
                self._hulls[i] = g
        return self._hulls[i]

    def shape(self, i: int, geometry: str = "mesh"):
        """Geometry i as coal measures it: the loaded geometry (``"mesh"``) or its hull."""
        return self.geometry.geometryObjects[i].geometry if geometry == "mesh" else self.hull(i)

    def transform(self, M: np.ndarray):
        """A 4×4 placement as a coal Transform3s."""
        return self.coal.Transform3s(np.ascontiguousarray(M[:3, :3]), np.ascontiguousarray(M[:3, 3]))

    def distance(self, shape1, M1, shape2, M2) -> tuple[float, np.ndarray, np.ndarray]:
        """coal's distance [m] of two placed shapes (placements 4×4 or coal Transform3s) and their
        nearest points (root frame)."""
        T1 = M1 if isinstance(M1, self.coal.Transform3s) else self.transform(M1)
        T2 = M2 if isinstance(M2, self.coal.Transform3s) else self.transform(M2)
        res = self.coal.DistanceResult()
        d = self.coal.distance(shape1, T1, shape2, T2, self._request, res)
        return float(d), np.array(res.getNearestPoint1()), np.array(res.getNearestPoint2())

    def bound(self, shape1, T1, shape2, T2) -> float:
        """coal's distance [m] of two placed shapes (coal Transform3s), the value only."""
        return float(self.coal.distance(shape1, T1, shape2, T2, self._request, self.coal.DistanceResult()))

    # -- distances at one pose --------------------------------------------------------------
    def link_distance(self, a: str, b: str, theta, geometry: str = "mesh") -> float:
        """The distance [m] between two links' collision geometries at θ (<= 0 in contact)."""
        M = self.placements(theta)
        return min(
            self.distance(self.shape(i, geometry), M[i], self.shape(j, geometry), M[j])[0]
            for i in self.geometries(a)
            for j in self.geometries(b)
        )

    def obstacle_distance(self, link: str, obstacle, theta, geometry: str = "mesh") -> float:
        """The distance [m] of a link's collision geometry from an obstacle at θ (<= 0 in contact).

        Raises:
            InvalidProblemError: The obstacle has no coal shape (:func:`obstacle_shape`).
        """
        shape, T = obstacle_shape(self.coal, obstacle)
        M = self.placements(theta)
        geometry = self.against(shape, geometry)
        return min(self.distance(self.shape(i, geometry), M[i], shape, T)[0] for i in self.geometries(link))

    def against(self, shape, geometry: str) -> str:
        """The geometry to measure against a coal ``shape``: a half-space measures the hulls
        (exact: a mesh's lowest point along the normal is a vertex, and coal's triangle-mesh
        distance to a half-space is not the meshes' distance)."""
        return "convex" if isinstance(shape, self.coal.Halfspace) else geometry


def _shape_points(g) -> np.ndarray:
    """Points of a coal geometry in its own frame: vertices, corners or surface points, (k, 3)."""
    if hasattr(g, "vertices"):
        return np.asarray(g.vertices(), float).reshape(-1, 3)
    kind = type(g).__name__
    if kind == "Box":
        h = np.asarray(g.halfSide, float)
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    u = np.random.default_rng(0).normal(size=(400, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    if kind == "Sphere":
        return g.radius * u
    if kind in ("Capsule", "Cylinder"):
        r, half = float(g.radius), float(g.halfLength)
        side = np.column_stack(
            [r * u[:, :2] / np.linalg.norm(u[:, :2], axis=1, keepdims=True), half * u[:, 2]]
        )
        if kind == "Capsule":
            caps = r * u + np.outer(np.sign(u[:, 2]), [0, 0, half])
            return np.vstack([side, caps])
        rim = side.copy()
        rim[:, 2] = np.where(rim[:, 2] >= 0, half, -half)
        return np.vstack([side, rim])
    raise InvalidProblemError(f"no points for a coal {kind}")


def _frame(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A placement whose z axis runs from a to b, centered between them (4×4)."""
    M = np.eye(4)
    d = np.asarray(b, float) - np.asarray(a, float)
    length = float(np.linalg.norm(d))
    z = d / length if length > 0 else np.array([0.0, 0.0, 1.0])
    x = np.cross(z, [1.0, 0.0, 0.0] if abs(z[0]) < 0.9 else [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    M[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    M[:3, 3] = 0.5 * (np.asarray(a, float) + np.asarray(b, float))
    return M


def obstacle_shape(coal, obstacle) -> tuple[Any, np.ndarray]:
    """An obstacle as a coal shape and its placement (4×4, the robot's root frame).

    Boxes, half-spaces, balls (against the capsules), capsules and cylinders convert exactly.

    Raises:
        InvalidProblemError: Any other obstacle (a ball against a robot point or segment keeps a
            point out, not the links; a custom obstacle has no shape here).
    """
    M = np.eye(4)
    if isinstance(obstacle, BoxObstacle) and len(obstacle.center) == 3:
        M[:3, :3], M[:3, 3] = obstacle.rotation, obstacle.center
        return coal.Box(*(2.0 * np.asarray(obstacle.half_extents, float))), M
    if isinstance(obstacle, HalfSpaceObstacle) and len(obstacle.normal) == 3:
        return coal.Halfspace(np.asarray(obstacle.normal, float), float(obstacle.offset)), M
    if isinstance(obstacle, BallObstacle) and not obstacle.robot_points and len(obstacle.center) == 3:
        M[:3, 3] = obstacle.center
        return coal.Sphere(float(obstacle.radius)), M
    if isinstance(obstacle, CapsuleObstacle) and len(obstacle.a) == 3:
        length = float(np.linalg.norm(np.asarray(obstacle.b) - np.asarray(obstacle.a)))
        return coal.Capsule(float(obstacle.radius), length), _frame(
            np.asarray(obstacle.a, float), np.asarray(obstacle.b, float)
        )
    if isinstance(obstacle, CylinderObstacle):
        c, u, h = np.asarray(obstacle.center), np.asarray(obstacle.axis), 0.5 * obstacle.length
        return coal.Cylinder(float(obstacle.radius), float(obstacle.length)), _frame(c - h * u, c + h * u)
    what = (
        "keeps a robot point out, not the links"
        if getattr(obstacle, "robot_points", ())
        else "has no coal shape"
    )
    raise InvalidProblemError(f"obstacle {obstacle.name!r} ({type(obstacle).__name__}) {what}")


def capsule_link(name: str, links: Sequence[str]) -> str | None:
    """The URDF link a capsule of :meth:`SerialChain.from_urdf <redres.SerialChain.from_urdf>`
    belongs to: its name, or its name less a ``_<k>`` suffix (a link with several); None if neither
    is one of ``links``."""
    if name in links:
        return name
    stem, _, k = name.rpartition("_")
    return stem if k.isdigit() and stem in links else None


# -- the report -------------------------------------------------------------------------------
