r"""Link capsules from a URDF's ``<collision>`` geometry, and a capsule fitted to a mesh.

:func:`chain_volumes` gives the capsules of a chain's links (:meth:`SerialChain.from_urdf
<redres.SerialChain.from_urdf>` with ``collision=``), each fixed in the frame of one link of the
chain. The links read are the chain's own, root to end effector, each followed by the links
fixed to it through fixed joints only (a hand, a flange, a base cover); links behind a movable
joint that is not on the chain (another arm, the fingers, a head) get no volume.

Each ``<collision>`` element is one capsule, with its ``<origin>``:

- ``<sphere>``, ``<cylinder>``, ``<capsule>``, ``<box>``: the enclosing capsule of
  :func:`redres.model.world.geometry.enclosing_capsule` (exact; a cylinder's and a box's the smallest
  on their axes);
- a ``<cylinder>`` with a ``<sphere>`` of its radius centered on each end of its axis (to
  :data:`CAP_TOLERANCE` of the larger of its radius and length) is one capsule: the way a URDF
  without ``<capsule>`` writes one (Franka's ``panda_collision.urdf`` writes every link so);
- ``<mesh>``: with ``mode="mesh"`` the capsule :func:`fit_capsule` fits to the mesh's vertices
  (read by the optional ``trimesh`` package, COLLADA files through ``pycollada``: the
  ``collision`` extra), else none (the caller names those links).

A link with one capsule gives it the link's name; a link with several numbers them
``<link>_1``, ``<link>_2``, ... in file order.
"""

from __future__ import annotations

import importlib.util
import io
import os
import stat
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...._io import access_error
from ....exceptions import FileAccessError, FileFormatError, InvalidProblemError, MissingDependencyError
from ...world.geometry import enclosing_capsule
from .chain import Chain
from .elements import Collision
from .reader import URDF
from .stl import is_binary_stl, stl_vertices

__all__ = [
    "CAP_TOLERANCE",
    "MAX_COLLISION_EXTENT",
    "MAX_MESH_BYTES",
    "MESH_FORMATS",
    "LinkVolume",
    "attached_links",
    "chain_volumes",
    "fit_capsule",
    "mesh_path",
    "mesh_vertices",
]

#: How far (relative to the larger of a cylinder's radius and length) a sphere's center and
#: radius may be from the cylinder's end and radius to be read as its end cap.
CAP_TOLERANCE = 1e-3


@dataclass(frozen=True)
class LinkVolume:
    """A capsule fixed in the frame of one link of a chain.

    Attributes:
        name: The capsule's name (the link's, numbered when the link has several).
        link: The URDF link whose ``<collision>`` it encloses.
        frame: The chain link it is fixed in (``link`` itself, or the chain link ``link`` is
            fixed to).
        a, b: The core's ends in ``frame``'s coordinates [m], shape (3,) each.
        radius: The radius [m].
        source: What it encloses: ``"sphere"``, ``"cylinder"``, ``"capsule"``, ``"box"``,
            ``"capped cylinder"`` or ``"mesh"``.
    """

    name: str
    link: str
    frame: str
    a: np.ndarray
    b: np.ndarray
    radius: float
    source: str


def attached_links(model: URDF, chain: Chain) -> list[tuple[str, str, np.ndarray]]:
    """The links of the chain, each followed by the links fixed to it (fixed joints only).

    Returns:
        ``(link, chain link, T)`` in chain order, T the link's frame in the chain link's, 4×4.
    """
    on_chain = [chain.root] + [j.child for j in chain.path]
    below: dict[str, list] = {}
    for j in model.joints.values():
        below.setdefault(j.parent, []).append(j)
    out = []
    for link in on_chain:
        stack = [(link, np.eye(4))]
        while stack:
            name, T = stack.pop(0)
            out.append((name, link, T))
            stack[:0] = [
                (j.child, T @ j.origin)
                for j in below.get(name, [])
                if j.type == "fixed" and j.child not in on_chain
            ]
    return out


def chain_volumes(
    model: URDF, chain: Chain, mode: bool | str, package_dirs=None
) -> tuple[list[LinkVolume], list[str]]:
    """The capsules of a chain's links (see the module docstring).

    Args:
        model: The URDF.
        chain: The chain of ``model``.
        mode: True (primitives; meshes skipped) or ``"mesh"`` (meshes fitted too).
        package_dirs: Folders to find ``package://`` meshes in (see :func:`mesh_path`).

    Returns:
        ``(volumes, skipped)``: the capsules in chain order, and the links whose mesh elements
        were skipped (``mode=True``).

    Raises:
        MissingDependencyError: ``mode="mesh"`` and a mesh to read, without ``trimesh``.
        FileAccessError, FileFormatError: a mesh file that is not found or not read.
    """
    volumes: list[LinkVolume] = []
    skipped: list[str] = []
    for link, frame, T in attached_links(model, chain):
        found = []
        for element in model.collisions(link):
            _check_extent(link, element)
        for c in _capsule_elements(model.collisions(link)):
            if isinstance(c, _CappedCylinder):
                a, b, r = c.a, c.b, c.radius
            elif c.kind == "mesh":
                if mode != "mesh":
                    if link not in skipped:
                        skipped.append(link)
                    continue
                if c.filename is None:  # the parser refuses such a mesh
                    raise FileFormatError(f"link {link}: a <mesh> without a filename")
                a, b, r = fit_capsule(mesh_vertices(mesh_path(c.filename, model.source, package_dirs), c))
            else:
                a, b, r = enclosing_capsule(c.kind, c.dims, c.origin)
            found.append((c.kind, T[:3, :3] @ a + T[:3, 3], T[:3, :3] @ b + T[:3, 3], float(r)))
        for k, (kind, a, b, r) in enumerate(found):
            name = link if len(found) == 1 else f"{link}_{k + 1}"
            volumes.append(LinkVolume(name, link, frame, a, b, r, kind))
    return volumes, skipped


def _check_extent(link: str, c: Collision) -> None:
    """Refuse a primitive larger than :data:`MAX_COLLISION_EXTENT` (a 1e300 box), naming it."""
    if c.kind == "mesh":  # its scale: checked with its vertices
        return
    dims = np.asarray(c.dims, float)
    if dims.size and not float(np.max(np.abs(dims))) <= MAX_COLLISION_EXTENT:
        raise InvalidProblemError(
            f"link {link}: its <{c.kind}> of dimensions {dims.tolist()} is larger than "
            f"MAX_COLLISION_EXTENT = {MAX_COLLISION_EXTENT:g} m; give its size in meters"
        )


@dataclass(frozen=True)
class _CappedCylinder:
    """A cylinder and the two spheres on its ends, as one capsule (link frame [m])."""

    a: np.ndarray
    b: np.ndarray
    radius: float
    kind: str = "capped cylinder"


def _capsule_elements(collisions: Sequence[Collision]) -> list[Collision | _CappedCylinder]:
    """The elements, one per capsule: each capped cylinder's three elements merged into one
    :class:`_CappedCylinder`, the others as they are (in the order of the first of each)."""
    used: set[int] = set()
    out: list[tuple[int, Collision | _CappedCylinder]] = []
    spheres = [i for i, c in enumerate(collisions) if c.kind == "sphere"]
    for i, c in enumerate(collisions):
        if c.kind != "cylinder":
            continue
        r, length = c.dims
        tol = CAP_TOLERANCE * max(r, length)
        ends = [c.origin[:3, :3] @ [0.0, 0.0, s * length / 2] + c.origin[:3, 3] for s in (-1, 1)]
        caps: list[int] = []
        for e in ends:
            near = [
                k
                for k in spheres
                if k not in used
                and abs(collisions[k].dims[0] - r) <= tol
                and np.linalg.norm(collisions[k].origin[:3, 3] - e) <= tol
            ]
            caps += near[:1]
        if len(caps) < 2 or caps[0] == caps[1]:
            continue
        a, b = (collisions[k].origin[:3, 3] for k in caps)
        # the spheres' radius, grown to hold the cylinder's rim where its ends miss the centers
        slack = max(np.linalg.norm(ends[0] - a), np.linalg.norm(ends[1] - b))
        radius = max(r, *(collisions[k].dims[0] for k in caps)) + slack
        used.update((i, *caps))
        out.append((i, _CappedCylinder(a, b, radius)))
    out += [(i, c) for i, c in enumerate(collisions) if i not in used]
    return [item for _, item in sorted(out, key=lambda x: x[0])]


# -- meshes ---------------------------------------------------------------------------------
#: Largest mesh file [bytes] read (checked before it is read or parsed): 64 MiB, several times
#: a robot's largest collision mesh; parsing takes several times its size in memory.
MAX_MESH_BYTES = 64 * 2**20

#: Largest size [m] of a link's collision geometry: a primitive's dimensions, a mesh's vertex
#: coordinates times its scale (a link is not a kilometer long).
MAX_COLLISION_EXTENT = 1e3

#: The mesh formats read, by suffix (trimesh's readers; COLLADA through pycollada). Archives
#: (.zip, .zae, .tar.gz, ...) and scenes that name other files (.gltf, .glb, .3mf) are not.
MESH_FORMATS = {".stl": "stl", ".obj": "obj", ".ply": "ply", ".off": "off", ".dae": "dae"}

_ARCHIVE_MAGIC = (b"PK\x03\x04", b"\x1f\x8b", b"BZh", b"\xfd7zXZ\x00", b"7z\xbc\xaf\x27\x1c")


def mesh_path(filename: str, source: Path | None, package_dirs=None) -> Path:
    """The file a URDF ``<mesh filename=...>`` names: a plain file inside the URDF's folder, a
    folder of ``package_dirs`` or the package folder a ``package://`` path names.

    ``package://<package>/<rest>`` is looked for as ``<folder>/<package>/<rest>`` and
    ``<folder>/<rest>`` for each folder of ``package_dirs`` (the folders that hold packages, as
    for pinocchio and ROS; or a package's own folder), then as ``<folder>/<package>/<rest>`` for
    the URDF file's folder and each folder above it, nearest first (and ``<folder>/<rest>`` for
    one of them named ``<package>``): the file must stay inside that package folder (symbolic
    links resolved), ``<package>`` is one path component and ``<rest>`` holds no ``..``.
    ``file://`` and plain paths (relative ones from the URDF's folder) must resolve inside the
    URDF's folder or a folder of ``package_dirs``. Only regular files are read (no FIFO, device
    or folder).

    Args:
        filename: As written in the URDF.
        source: The URDF file, or None (a URDF given as text: only ``package_dirs`` are searched).
        package_dirs: A folder or a list of folders, or None.

    Raises:
        FileAccessError: No such file (the places searched are listed), or one outside the
            folders above (with the ``package_dirs=`` that would allow it).
    """
    dirs = [
        Path(d)
        for d in (
            []
            if package_dirs is None
            else [package_dirs]
            if isinstance(package_dirs, (str, os.PathLike))
            else list(package_dirs)
        )
    ]
    here = [] if source is None else list(Path(source).resolve().parents)
    roots = [*dirs, *([] if source is None else [Path(source).resolve().parent])]
    candidates: list[tuple[Path, list[Path]]] = []  # (path, the folders it must stay in)
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://") :].partition("/")
        bad = not package or package in (".", "..") or "\\" in package or rest.startswith("/")
        if bad or ".." in Path(rest).parts:
            raise FileAccessError(
                f"mesh {filename!r}: a package:// path must be package://<package>/<path inside it>, "
                "without '..': redres reads meshes only inside their package"
            )
        for d in dirs:
            candidates += [(d / package / rest, [d / package]), (d / rest, [d])]
        for d in here:
            candidates.append((d / package / rest, [d / package]))
            if d.name == package:
                candidates.append((d / rest, [d]))
    else:
        path = Path(filename[len("file://") :] if filename.startswith("file://") else filename)
        if not path.is_absolute() and source is not None:
            path = Path(source).resolve().parent / path
        candidates = [(path, roots)] if path.is_absolute() else []
    outside: list[tuple[Path, list[Path]]] = []
    for p, inside in candidates:
        if not os.path.lexists(p):
            continue
        real = Path(os.path.realpath(p))
        if not any(real.is_relative_to(Path(os.path.realpath(r))) for r in inside):
            outside.append((real, inside))
            if filename.startswith("package://"):
                continue  # a link out of one folder's package: look on in the others
            break
        try:
            st = real.stat()
        except OSError as e:
            raise access_error(real, e, "read the mesh") from e
        if not stat.S_ISREG(st.st_mode):
            raise FileAccessError(
                f"mesh {filename!r} is {str(real)!r}, which is not a regular file (a folder, FIFO or "
                "device): redres reads meshes only from plain files"
            )
        return real
    if outside:
        real, inside = outside[0]
        allowed = ", ".join(repr(str(r)) for r in inside) or "none: the URDF was given as text"
        raise FileAccessError(
            f"mesh {filename!r} is {str(real)!r}, outside the URDF's folder and package_dirs "
            f"({allowed}): redres reads meshes only there; pass package_dirs=[{str(real.parent)!r}] "
            "(or the folder that holds its package) to allow it"
        )
    shown = ", ".join(str(p) for p, _ in candidates[:4]) + (", ..." if len(candidates) > 4 else "")
    raise FileAccessError(
        f"mesh {filename!r} not found (searched {shown or 'nowhere: the URDF was given as text'}); "
        "pass package_dirs= the folder that holds its package"
    )


def mesh_vertices(path: Path, collision: Collision) -> np.ndarray:
    """The vertices of a ``<collision>`` mesh in the link frame [m], shape (k, 3): the file's
    vertices (every part of a scene, placed by its transforms) times ``scale``, then ``<origin>``.

    The file is read by redres (at most :data:`MAX_MESH_BYTES`, its size checked before); an STL
    file's vertices are parsed here (:func:`~redres.model.robots.urdf.stl.stl_vertices`, trimesh's
    vertices without importing it), the bytes of the other formats (:data:`MESH_FORMATS`, by
    suffix) handed to trimesh: it opens no other file, no archive.

    Raises:
        MissingDependencyError: ``trimesh`` (or, for a ``.dae`` file, ``pycollada``) is missing
            for a mesh that is not STL.
        FileFormatError: The file is not of a mesh format read (an archive, say), is larger than
            :data:`MAX_MESH_BYTES`, is not a mesh of its format, or has no vertices.
        InvalidProblemError: The vertices times ``scale`` reach beyond :data:`MAX_COLLISION_EXTENT`
            (a scale of 1e300, or a millimeter file read as meters at 1e6).
    """
    kind = MESH_FORMATS.get(path.suffix.lower())
    if kind is None:
        raise FileFormatError(
            f"mesh {str(path)!r}: {path.suffix or 'no suffix'!r} is not a mesh format redres reads "
            f"({', '.join(MESH_FORMATS)}); archives and scenes are not opened: extract or convert it"
        )
    if kind != "stl":  # STL is read here (redres.model.robots.urdf.stl), the others by trimesh
        try:
            import trimesh
        except ImportError as e:
            raise MissingDependencyError("collision='mesh'", "trimesh", "collision") from e
    if kind == "dae" and importlib.util.find_spec("collada") is None:  # trimesh's reader
        raise MissingDependencyError("collision='mesh' on a COLLADA (.dae) mesh", "pycollada", "collision")
    data = _mesh_bytes(path)
    if data.startswith(_ARCHIVE_MAGIC):
        raise FileFormatError(
            f"mesh {str(path)!r} is a compressed archive, not a {kind.upper()} file: redres does not "
            "decompress meshes (extract it)"
        )
    if kind != "ply" and not (kind == "stl" and is_binary_stl(data)):
        try:
            data.decode("utf-8")
        except UnicodeDecodeError as e:
            raise FileFormatError(
                f"mesh {str(path)!r} is not a {kind.upper()} file: its bytes are neither "
                f"{'a binary STL (84 + 50 × triangles bytes) nor ' if kind == 'stl' else ''}UTF-8 text "
                f"(byte {e.start}); re-export the mesh"
            ) from e
    try:
        if kind == "stl":
            vertices = stl_vertices(data)
        else:
            mesh = trimesh.load(io.BytesIO(data), file_type=kind, force="mesh")
            vertices = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), float).reshape(-1, 3)
    except Exception as e:  # trimesh raises many kinds on a file it cannot parse
        reader = "redres" if kind == "stl" else "trimesh"
        raise FileFormatError(
            f"mesh {str(path)!r}: not a {kind.upper()} mesh {reader} can read ({type(e).__name__}: "
            f"{str(e)[:200]}); re-export the mesh"
        ) from e
    if not len(vertices) or not np.all(np.isfinite(vertices)):
        raise FileFormatError(f"mesh {str(path)!r}: the mesh has no (finite) vertices")
    with np.errstate(over="ignore", invalid="ignore"):
        V = vertices * np.asarray(collision.dims, float)
        largest = float(np.max(np.abs(V)))
    if not largest <= MAX_COLLISION_EXTENT:
        raise InvalidProblemError(
            f"mesh {str(path)!r}: its vertices times scale={np.asarray(collision.dims).tolist()} reach "
            f"{largest:.3g} m, beyond MAX_COLLISION_EXTENT = {MAX_COLLISION_EXTENT:g} m; give the "
            "<mesh scale> of the file's units (1 for meters, 0.001 for millimeters)"
        )
    return V @ collision.origin[:3, :3].T + collision.origin[:3, 3]


def _mesh_bytes(path: Path) -> bytes:
    """The file's bytes, its size checked before they are read (and while)."""
    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if size > MAX_MESH_BYTES:
                raise FileFormatError(_too_large(path, size))
            data = f.read(MAX_MESH_BYTES + 1)
    except OSError as e:
        raise access_error(path, e, "read the mesh") from e
    if len(data) > MAX_MESH_BYTES:
        raise FileFormatError(_too_large(path, len(data)))
    return data


def _too_large(path: Path, size: int) -> str:
    return (
        f"mesh {str(path)!r} is {size / 2**20:,.1f} MiB, more than MAX_MESH_BYTES = "
        f"{MAX_MESH_BYTES / 2**20:g} MiB (redres.model.robots.urdf.collision): simplify it (a "
        "collision mesh needs few triangles; a convex hull will do), give a <cylinder> or <capsule>, "
        "or raise the limit"
    )


def fit_capsule(points) -> tuple[np.ndarray, np.ndarray, float]:
    r"""The capsule of smallest radius around points, on their principal axis.

    The axis direction u is the principal axis of the points (the eigenvector of the largest
    eigenvalue of their covariance). Across it, the points' projections onto the plane normal to
    u get their smallest enclosing circle (Welzl's algorithm, exact): its center places the axis
    and its radius R is the capsule's, the smallest of any capsule along u. Along it, the core
    is the shortest segment [t_a, t_b] on the axis that keeps every point within R: a point at
    axial position t_i and distance ρ_i from the axis needs
    :math:`t_a \le t_i + s_i`, :math:`t_b \ge t_i - s_i`, :math:`s_i = \sqrt{R^2 - \rho_i^2}`,
    so :math:`t_a = \min_i(t_i + s_i)`, :math:`t_b = \max_i(t_i - s_i)` (one point, a ball, when
    they cross). Every point is inside (to rounding); the points on the enclosing circle touch
    the cylindrical part and those that set t_a or t_b touch a cap.

    Args:
        points: Points [length units], shape (k, 3), k >= 1.

    Returns:
        ``(a, b, radius)``: the core's ends, shape (3,) each, and the radius.
    """
    P = np.unique(np.asarray(points, float).reshape(-1, 3), axis=0)
    if not len(P) or not np.all(np.isfinite(P)):
        raise InvalidProblemError("fit_capsule needs finite points, shape (k, 3), k >= 1")
    center = P.mean(axis=0)
    X = P - center
    u = np.linalg.eigh(X.T @ X)[1][:, -1]
    basis = np.linalg.svd(np.eye(3) - np.outer(u, u))[0][:, :2]  # two unit vectors normal to u
    Q, t = X @ basis, X @ u
    c2, R = _enclosing_circle(Q)
    s = np.sqrt(np.maximum(R**2 - np.sum((Q - c2) ** 2, axis=1), 0.0))
    lo, hi = float(np.min(t + s)), float(np.max(t - s))
    if lo > hi:
        lo = hi = 0.5 * (lo + hi)
    axis_point = center + basis @ c2
    return axis_point + lo * u, axis_point + hi * u, float(R)


def _enclosing_circle(Q: np.ndarray) -> tuple[np.ndarray, float]:
    """The smallest circle around 2-D points (k, 2): ``(center (2,), radius)``.

    Welzl's randomized incremental algorithm: a point outside the circle so far is on the
    boundary of the circle of the points before it (and so on for two and three boundary
    points), expected O(k); each scan for the next point outside is one numpy pass.
    """
    P = Q[np.random.default_rng(0).permutation(len(Q))]
    return _circle_with(P, [])


def _circle_with(P: np.ndarray, boundary: list[np.ndarray]) -> tuple[np.ndarray, float]:
    """The smallest circle around ``P`` with the ``boundary`` points (0–2) on it."""
    if len(boundary) == 2:
        c, r = 0.5 * (boundary[0] + boundary[1]), 0.5 * float(np.linalg.norm(boundary[0] - boundary[1]))
    elif len(boundary) == 1:
        c, r = boundary[0], 0.0
    else:
        if not len(P):
            return np.zeros(2), 0.0
        c, r = P[0], 0.0
    start = 0 if boundary else 1
    i = start
    while i < len(P):
        out = np.linalg.norm(P[i:] - c, axis=1) > r * (1 + 1e-12) + 1e-300
        if not out.any():
            break
        i += int(np.argmax(out))
        if len(boundary) == 2:
            c, r = _circumcircle(boundary[0], boundary[1], P[i])
        else:
            c, r = _circle_with(P[:i], [*boundary, P[i]])
        i += 1
    return c, r


def _circumcircle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, float]:
    """The circle through three points (the smallest around them when they are collinear)."""
    ab, ac = b - a, c - a
    d = 2.0 * (ab[0] * ac[1] - ab[1] * ac[0])
    if abs(d) <= 1e-14 * max(float(ab @ ab), float(ac @ ac), 1e-300):  # collinear: the two farthest
        pairs = [(a, b), (a, c), (b, c)]
        p, q = max(pairs, key=lambda pq: float(np.linalg.norm(pq[0] - pq[1])))
        return 0.5 * (p + q), 0.5 * float(np.linalg.norm(p - q))
    ux = (ac[1] * (ab @ ab) - ab[1] * (ac @ ac)) / d
    uy = (ab[0] * (ac @ ac) - ac[0] * (ab @ ab)) / d
    off = np.array([ux, uy])
    return a + off, float(np.linalg.norm(off))
