"""The vertices of an STL mesh, read with numpy (binary and ASCII STL).

Most robots' collision meshes are STL (the UR arms, the Panda's chain, the xArm7); reading them
here keeps trimesh (and the scipy it imports, about a second) out of a work cell's build. The
vertices are trimesh's: those of the triangles in file order, the ones within
:data:`MERGE_DIGITS` decimals of an earlier one merged into it (trimesh's ``merge_vertices``), so
that a capsule fitted to them is the one fitted to trimesh's.
"""

from __future__ import annotations

import re

import numpy as np

__all__ = ["MERGE_DIGITS", "is_binary_stl", "stl_vertices"]

#: Vertices equal to this many decimals [m] are one vertex (trimesh's ``tol.merge`` = 1e-8).
MERGE_DIGITS = 8

_TRIANGLE = np.dtype([("normal", "<f4", 3), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])
_VERTEX = re.compile(rb"^\s*vertex\s+(\S+)\s+(\S+)\s+(\S+)\s*$", re.M)


def is_binary_stl(data: bytes) -> bool:
    """Whether ``data`` is sized as a binary STL: 84 bytes, then 50 per triangle of its count."""
    return len(data) >= 84 and len(data) == 84 + 50 * int.from_bytes(data[80:84], "little")


def stl_vertices(data: bytes) -> np.ndarray:
    """The distinct vertices of a binary or ASCII STL file's bytes, shape (k, 3), in file order.

    Raises:
        ValueError: ASCII bytes whose ``vertex`` lines are not three numbers each.
    """
    if is_binary_stl(data):
        n = int.from_bytes(data[80:84], "little")
        raw = np.frombuffer(data, dtype=_TRIANGLE, count=n, offset=84)["vertices"].reshape(-1, 3)
    else:
        found = _VERTEX.findall(data)
        if len(found) % 3:
            raise ValueError(f"{len(found)} vertex lines: not three per facet")
        raw = np.array(found, dtype=float).reshape(-1, 3)
    vertices = np.asarray(raw, float)
    with np.errstate(invalid="ignore", over="ignore"):
        keys = np.round(vertices * 10.0**MERGE_DIGITS)
    if not np.all(np.isfinite(keys)):
        return vertices  # the caller refuses non-finite vertices by name
    _, first = np.unique(keys, axis=0, return_index=True)
    return vertices[np.sort(first)]
