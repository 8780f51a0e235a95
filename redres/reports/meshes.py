r"""A Solution checked against the URDF's own collision meshes (pinocchio + coal), beside its verdict.

The verdict (:mod:`redres.results.verdict`) measures the link *capsules*. :func:`check_meshes`
measures the same motion on the real geometry: the URDF's ``<collision>`` elements as pinocchio
loads them (meshes as coal's triangle BVHs, primitives as coal shapes), placed by pinocchio's own
forward kinematics of the URDF (an independent computation), at every sample of the motion:

- against each obstacle of the problem (a box, a half-space, a ball, a capsule or a cylinder,
  each converted to its coal shape), every link that the obstacle keeps out: the links of its
  capsules (all of the chain's links with collision geometry for ``links=None``);
- between links: the link pairs of the problem's self-collision pairs (each capsule pair mapped
  to the two links the capsules belong to), and with ``srdf=`` every pair of links with collision
  geometry that the SRDF does not disable (``<disable_collisions link1= link2=/>``).

Each pair gets its smallest distance over the samples, when and where (the nearest points, in
the chain's root frame), its capsule distance at the same samples (what the verdict measures) and
a pass/fail against a margin (:class:`MeshReport`). The verdict itself is not changed.

**The minimum, exactly, cheaply.** A coal distance between two triangle meshes costs 0.3–1 ms,
so a motion of 1,000 samples and 40 pairs would take most of a minute. Each mesh's convex hull
(coal's ``Convex``) contains it, so its distance (GJK, ~15 µs) is a lower bound of the mesh's; per
pair the samples are visited in increasing order of that bound and the exact mesh distance is
computed until the bound reaches the smallest distance found: the result is the exact minimum
over the samples, usually after a handful of exact calls. ``geometry="convex"`` reports the
hulls' distances themselves (signed: minus the depth when the hulls overlap).

**Against a half-space** the hulls are measured (the same vertices, so the same lowest point):
coal 3.0's distance of a triangle mesh from a half-space over-reported it by up to 6.3 cm on the
Panda's links at random poses, where the hull's is exact to 1e-16 m.

**What a mesh distance is.** Meshes are triangle soups: coal's distance is the distance between
their triangles, 0 or below when triangles touch or cross (the depth is coal's per-triangle value,
not the depth of the volume). A mesh entirely inside another geometry (a small ball inside a
link's closed surface, one link's mesh inside another's) touches no triangle and is measured as
clear; the convex hulls (``geometry="convex"``) do not have this blind spot.

Lengths are in metres (a URDF's units), times in seconds.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from itertools import combinations
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import (
    FileFormatError,
    InvalidOptionError,
    InvalidProblemError,
)
from ..model.robots.urdf.srdf import disabled_pairs
from ..model.symbolic.sampling import verdict_times
from ..model.world import (
    SelfCollision,
)
from ..results.measurement import measure_samples
from .mesh_scene import GEOMETRIES, MeshScene, capsule_link, obstacle_shape

if TYPE_CHECKING:
    from ..model.problem import Problem
    from ..results.solution import Solution

__all__ = [
    "MeshPair",
    "MeshReport",
    "check_meshes",
]

#: Slack [m] on the convex lower bound before it stops the exact search (coal's GJK tolerance).
BOUND_SLACK = 1e-6


@dataclass(frozen=True)
class MeshPair:
    """One pair measured on the real geometry over a motion: a link and an obstacle, or two links.

    Attributes:
        kind: ``"obstacle"`` or ``"self"``.
        name: The obstacle's name; for two links the self-collision obstacle's name, or
            ``"srdf"`` for a pair only the SRDF asks for.
        links: The link ``(link,)``, or the two links.
        distance: The smallest distance over the samples [m]; <= 0 in contact.
        time: When [s].
        points: The nearest points then (on the link; on the obstacle or the second link), in the
            chain's root frame [m], shape (3,) each.
        capsule_distance: The smallest signed distance of the pair's capsules at the same samples
            (what the verdict measures: minus its penetration) [m]; None for a pair without
            capsules.
        capsule_time: When [s] (None without capsules).
        margin: The distance the pair must keep [m].
    """

    kind: str
    name: str
    links: tuple[str, ...]
    distance: float
    time: float
    points: tuple[np.ndarray, np.ndarray] = field(repr=False)
    capsule_distance: float | None
    capsule_time: float | None
    margin: float

    @property
    def passed(self) -> bool:
        """Whether the meshes keep the margin over the whole motion."""
        return self.distance >= self.margin

    @property
    def label(self) -> str:
        """``"box: panda_link6"`` or ``"panda_link2 / panda_hand"``."""
        return f"{self.name}: {self.links[0]}" if self.kind == "obstacle" else " / ".join(self.links)

    def summary(self) -> dict[str, Any]:
        """A JSON-able dict of the fields (points as lists) and ``passed``."""
        return {
            "kind": self.kind,
            "name": self.name,
            "links": list(self.links),
            "distance": self.distance,
            "time": self.time,
            "points": [p.tolist() for p in self.points],
            "capsule_distance": self.capsule_distance,
            "capsule_time": self.capsule_time,
            "margin": self.margin,
            "passed": self.passed,
        }

    def __str__(self) -> str:
        caps = "-" if self.capsule_distance is None else f"{self.capsule_distance * 1e3:+.1f} mm"
        verdict = "passed" if self.passed else "FAILED"
        return (
            f"{self.label}: mesh {self.distance * 1e3:+.1f} mm at t = {self.time:.3f} s "
            f"(capsules {caps}) {verdict}"
        )


@dataclass(frozen=True)
class MeshReport:
    """What :func:`check_meshes` found: every pair's smallest distance on the real geometry.

    Attributes:
        pairs: The obstacle pairs (problem order, then chain order), then the link pairs.
        skipped: ``(obstacle name, why)`` for obstacles the check cannot measure.
        margin: The distance every pair must keep [m].
        geometry: ``"mesh"`` or ``"convex"``.
        urdf: The URDF whose collision geometry was measured.
        samples: How many instants were measured.
        rate: Their rate [Hz], or None: the verdict's instants.
        seconds: Wall time of the check [s].
    """

    pairs: tuple[MeshPair, ...]
    skipped: tuple[tuple[str, str], ...]
    margin: float
    geometry: str
    urdf: Path
    samples: int
    rate: float | None
    seconds: float

    @property
    def passed(self) -> bool:
        """Whether every pair keeps the margin."""
        return all(p.passed for p in self.pairs)

    @property
    def failed(self) -> list[MeshPair]:
        """The pairs closer than the margin."""
        return [p for p in self.pairs if not p.passed]

    def obstacles(self) -> dict[str, MeshPair]:
        """The closest link of each obstacle measured: ``{obstacle name: pair}``."""
        out: dict[str, MeshPair] = {}
        for p in self.pairs:
            if p.kind == "obstacle" and (p.name not in out or p.distance < out[p.name].distance):
                out[p.name] = p
        return out

    @property
    def self_pairs(self) -> list[MeshPair]:
        """The link pairs, closest first."""
        return sorted((p for p in self.pairs if p.kind == "self"), key=lambda p: p.distance)

    def distance(self, name: str, link: str | None = None) -> float:
        """The smallest mesh distance [m] of an obstacle (to ``link``, or to any link), or of two
        links named ``"a / b"`` (either order)."""
        return self[name if link is None else f"{name}: {link}"].distance

    def __getitem__(self, label: str) -> MeshPair:
        """The pair of a :attr:`MeshPair.label` (two links in either order), or an obstacle's
        closest pair by the obstacle's name.

        Raises:
            KeyError: No such pair (the message lists the labels).
        """
        found = self.obstacles().get(label)
        if found is not None:
            return found
        for p in self.pairs:
            if p.label == label or (p.kind == "self" and " / ".join(p.links[::-1]) == label):
                return p
        raise KeyError(f"no pair {label!r}; the pairs: {', '.join(p.label for p in self.pairs)}")

    def summary(self) -> dict[str, Any]:
        """A JSON-able dict: ``passed``, the settings and each pair's :meth:`MeshPair.summary`."""
        return {
            "passed": self.passed,
            "margin": self.margin,
            "geometry": self.geometry,
            "urdf": str(self.urdf),
            "samples": self.samples,
            "rate": self.rate,
            "seconds": self.seconds,
            "skipped": [list(s) for s in self.skipped],
            "pairs": [p.summary() for p in self.pairs],
        }

    def __str__(self) -> str:
        where = f"{self.samples} samples" + ("" if self.rate is None else f" at {self.rate:g} Hz")
        head = "passed" if self.passed else f"FAILED: {len(self.failed)} of {len(self.pairs)} pairs"
        lines = [
            f"mesh check of {self.urdf.name} ({self.geometry}, {where}, margin {self.margin * 1e3:g} mm): "
            f"{head}; {len(self.pairs)} pairs in {self.seconds:.2g} s"
        ]
        obstacles = self.obstacles()
        if obstacles:
            lines.append("  obstacles (closest link):")
            lines += [f"    {p}" for p in obstacles.values()]
        self_pairs = self.self_pairs
        if self_pairs:
            shown = [p for p in self_pairs if not p.passed] or self_pairs[:5]
            shown = shown + [p for p in self_pairs[:5] if p not in shown]
            lines.append(f"  links ({len(self_pairs)} pairs, closest first):")
            lines += [f"    {p}" for p in shown]
            if len(self_pairs) > len(shown):
                rest = self_pairs[len(shown)]
                lines.append(
                    f"    ... {len(self_pairs) - len(shown)} more, all >= {rest.distance * 1e3:.1f} mm"
                )
        lines += [f"  not checked: {name} ({why})" for name, why in self.skipped]
        return "\n".join(lines)


# -- the check --------------------------------------------------------------------------------
@dataclass
class _Pair:
    """A pair to measure: its identity, its geometry units and its capsule rows."""

    kind: str
    name: str
    links: tuple[str, ...]
    units: list[tuple[int, Any, Any]]  # (geometry i, other geometry j or None, (shape, placement) or None)
    rows: list[int] = field(default_factory=list)


def _pairs(scene: MeshScene, problem: Problem, srdf) -> tuple[list[_Pair], list[tuple[str, str]]]:
    """What to measure: one pair per obstacle and link, one per two links (see the module docstring)."""
    links = scene.chain_links
    caps = {c.name: c for c in problem.capsules or ()}
    capsule_pairs = {f"capsules {a}-{b}": (a, b) for a in caps for b in caps if a != b}
    pairs: dict[tuple, _Pair] = {}
    skipped: list[tuple[str, str]] = []
    row = 0
    for ob, names in zip(problem.obstacles, problem.obstacle_pairs, strict=True):
        rows = range(row, row + len(names))
        row += len(names)
        if isinstance(ob, SelfCollision):
            for r, pname in zip(rows, names, strict=True):
                a, b = (capsule_link(c, links) for c in capsule_pairs[pname])
                if a is None or b is None or a == b or a not in scene.links or b not in scene.links:
                    continue
                key = ("self", *sorted((a, b), key=scene.links.index))
                if key not in pairs:
                    units = [(i, j, None) for i in scene.geometries(key[1]) for j in scene.geometries(key[2])]
                    pairs[key] = _Pair("self", ob.name, key[1:], units)
                pairs[key].rows.append(r)
            continue
        try:
            shape = obstacle_shape(scene.coal, ob)
        except InvalidProblemError as e:
            skipped.append((ob.name, str(e).split(") ", 1)[-1]))
            continue
        for r, pname in zip(rows, names, strict=True):
            link = capsule_link(pname.removeprefix("capsule "), links)
            if link is None or link not in scene.links:
                continue
            key = ("obstacle", ob.name, link)
            if key not in pairs:
                pairs[key] = _Pair(
                    "obstacle", ob.name, (link,), [(i, None, shape) for i in scene.geometries(link)]
                )
            pairs[key].rows.append(r)
    if srdf is not None:
        disabled = set(disabled_pairs(srdf))
        name = "srdf"
        for a, b in combinations(scene.all_links, 2):
            if frozenset((a, b)) in disabled:
                continue
            order = scene.all_links.index
            key = ("self", *sorted((a, b), key=order))
            if key not in pairs and ("self", key[2], key[1]) not in pairs:
                units = [(i, j, None) for i in scene.geometries(key[1]) for j in scene.geometries(key[2])]
                pairs[key] = _Pair("self", name, key[1:], units)
    return list(pairs.values()), skipped


def _measure(scene: MeshScene, pair: _Pair, M: list, k: int, geometry: str):
    """The pair's distance at sample k (placements M[k][i], coal Transform3s) with its nearest points."""
    best = (math.inf, np.zeros(3), np.zeros(3))
    for i, j, other in pair.units:
        if j is None:
            d = scene.distance(scene.shape(i, scene.against(other[0], geometry)), M[k][i], *other)
        else:
            d = scene.distance(scene.shape(i, geometry), M[k][i], scene.shape(j, geometry), M[k][j])
        if d[0] < best[0]:
            best = d
    return best


def _bounds(scene: MeshScene, pair: _Pair, M: list) -> np.ndarray:
    """The convex hulls' distance of the pair at every sample (a lower bound of the meshes'), (K,)."""
    out = np.full(len(M), math.inf)
    for i, j, other in pair.units:
        hi = scene.hull(i)
        if j is None:
            shape, T = other
            T = scene.transform(T)
            d = [scene.bound(hi, Mk[i], shape, T) for Mk in M]
        else:
            hj = scene.hull(j)
            d = [scene.bound(hi, Mk[i], hj, Mk[j]) for Mk in M]
        out = np.minimum(out, d)
    return out


def check_meshes(
    solution: Solution,
    urdf: str | os.PathLike | None = None,
    package_dirs=None,
    rate: float | None = None,
    margin: float = 0.0,
    srdf: str | os.PathLike | None = None,
    geometry: str = "mesh",
) -> MeshReport:
    """A Solution's motion measured on its URDF's own collision geometry (see the module docstring).

    Args:
        solution: A solution on a :meth:`SerialChain.from_urdf <redres.SerialChain.from_urdf>`
            robot, with its problem attached.
        urdf: The URDF file; default the one the robot was read from.
        package_dirs: Folders holding the packages of ``package://`` meshes; default the
            robot's (``rr.examples.robot`` gives example-robot-data's).
        rate: Samples per second [Hz] (:meth:`Solution.sample <redres.Solution.sample>`); None:
            the verdict's own instants (its nodes and ``samples_per_interval`` per interval).
        margin: The distance every pair must keep [m], >= 0 (default 0: no contact).
        srdf: An SRDF file: also every pair of links with collision geometry (fingers too) that
            its ``<disable_collisions>`` does not disable.
        geometry: ``"mesh"`` (the geometry as loaded: exact triangle-mesh distances) or
            ``"convex"`` (their convex hulls: signed, faster, conservative).

    Returns:
        The :class:`MeshReport`, one :class:`MeshPair` per obstacle and link and per two links.

    Raises:
        FileFormatError: The solution has no problem attached, or pinocchio cannot load the
            URDF's collision geometry.
        InvalidProblemError: The robot is not from a URDF file (pass ``urdf=`` for one read
            from URDF text).
        InvalidOptionError: A bad rate, margin or geometry.
        MissingDependencyError: pinocchio or coal is missing (``pip install 'redres[robots]'``).
    """
    start = time.perf_counter()
    if geometry not in GEOMETRIES:
        raise InvalidOptionError(f"geometry must be one of {', '.join(GEOMETRIES)}, got {geometry!r}")
    if not (isinstance(margin, (int, float)) and math.isfinite(margin) and margin >= 0):
        raise InvalidOptionError(f"margin must be a distance >= 0 [m], got {margin!r}")
    problem = solution.problem
    if problem is None:
        raise FileFormatError("check_meshes needs the solution's problem: Solution.load(path, problem)")
    scene = MeshScene(problem.robot, urdf, package_dirs)
    if rate is None:
        smp = problem.model.sample(
            solution.theta, solution.v, verdict_times(problem.t, problem.samples_per_interval)
        )
        t, q, qd = smp.t, smp.theta, smp.rate
    else:
        traj = solution.sample(rate)
        t, q, qd = traj.t, traj.q, traj.qd
    depth = measure_samples(problem, t, q, qd).depth  # (capsule pairs, K)
    M = [[scene.transform(P) for P in scene.placements(theta)] for theta in q]  # [K][G] coal placements
    todo, skipped = _pairs(scene, problem, srdf)
    out = []
    for pair in todo:
        bound = _bounds(scene, pair, M)
        if geometry == "convex":
            k = int(np.argmin(bound))
            best, k_best = _measure(scene, pair, M, k, "convex"), k
        else:
            best, k_best = (math.inf, np.zeros(3), np.zeros(3)), 0
            for k in np.argsort(bound, kind="stable"):
                if bound[k] - BOUND_SLACK >= best[0]:
                    break
                d = _measure(scene, pair, M, int(k), "mesh")
                if d[0] < best[0]:
                    best, k_best = d, int(k)
        cap, cap_t = None, None
        if pair.rows:
            series = -depth[pair.rows].max(axis=0)
            cap, cap_t = float(series.min()), float(t[int(np.argmin(series))])
        out.append(
            MeshPair(pair.kind, pair.name, pair.links, float(best[0]), float(t[k_best]),
                     (best[1], best[2]), cap, cap_t, float(margin))
        )  # fmt: skip
    return MeshReport(
        tuple(out), tuple(skipped), float(margin), geometry, scene.urdf, int(t.size), rate,
        time.perf_counter() - start,
    )  # fmt: skip
