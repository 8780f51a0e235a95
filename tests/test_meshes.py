"""The capsules fitted to the shipped meshes checked against the real geometry (pinocchio + coal),
and :func:`redres.check_meshes` on motions (issue 29, item 5).

The meshes here are the URDF's collision geometry as *pinocchio* loads it (assimp), placed by
pinocchio's forward kinematics: independent of the trimesh reading and the CasADi kinematics the
capsules come from.
"""

from __future__ import annotations

import sys
from functools import cache

import numpy as np
import pytest

import redres as rr

pytest.importorskip("pinocchio")
pytest.importorskip("coal")
if not rr.examples.robot_package_dirs():
    pytest.skip("example-robot-data is not installed", allow_module_level=True)
pytest.importorskip("trimesh")

from redres.reports.mesh_scene import MeshScene, capsule_link, obstacle_shape
from redres.reports.meshes import check_meshes

#: The shipped arms whose capsules are fitted to their meshes (the Kinova's COLLADA meshes take
#: ~8 s to fit: the slow tier).
ARMS = ["panda", "xarm7", "ur10", pytest.param("kinova", marks=pytest.mark.slow)]
#: How far a mesh vertex may lie outside its capsule [m] (rounding of the fit and of the two
#: kinematics).
INSIDE = 1e-9


@cache
def arm(name: str):
    robot = rr.examples.robot(name, collision="mesh")
    return robot, MeshScene(robot)


def poses(robot, count: int, seed: int = 0) -> np.ndarray:
    lo, hi = robot.joint_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    return np.random.default_rng(seed).uniform(lo, hi, (count, robot.n))


def segment_distance(P, a, b):
    ab = b - a
    s = np.clip((P - a) @ ab / max(float(ab @ ab), 1e-300), 0.0, 1.0)
    return np.linalg.norm(P - (a + s[:, None] * ab), axis=1)


def capsules_by_link(robot, scene):
    out: dict[str, list] = {}
    for c in robot.capsules:
        out.setdefault(capsule_link(c.name, scene.chain_links), []).append(c)
    return out


def ends(robot, capsule, theta):
    return tuple(np.asarray(robot.point(p, theta), float).ravel() for p in capsule.points)


@pytest.mark.parametrize("name", ARMS)
def test_every_vertex_of_the_real_meshes_is_inside_its_links_capsules(name):
    """At 40 random poses within the limits, every vertex of every link's collision geometry (as
    pinocchio loads and places it) lies inside the link's capsules: measured worst 4e-16 m
    (Panda, xArm7, UR10) and 1e-11 m (Kinova) outside, rounding."""
    robot, scene = arm(name)
    by_link = capsules_by_link(robot, scene)
    assert set(scene.links) <= set(by_link), "a link with collision geometry has no capsule"
    worst = {}
    for theta in poses(robot, 40):
        for link in scene.links:
            P = scene.vertices(link, theta)
            out = np.min(
                [segment_distance(P, *ends(robot, c, theta)) - c.radius for c in by_link[link]], axis=0
            )
            worst[link] = max(worst.get(link, -np.inf), float(out.max()))
    assert max(worst.values()) <= INSIDE, worst


def random_obstacles(rng, near: np.ndarray, count: int):
    """Obstacles of every shape around a point ``near``."""
    out = []
    for k in range(count):
        c = near + rng.normal(scale=0.15, size=3)
        R = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        R *= np.sign(np.linalg.det(R))
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        out += [
            rr.BoxObstacle(c, rng.uniform(0.01, 0.1, 3), rotation=R, name=f"box{k}"),
            rr.BallObstacle(c, rng.uniform(0.01, 0.1), name=f"ball{k}"),
            rr.CapsuleObstacle(c, c + 0.2 * u, rng.uniform(0.01, 0.05), name=f"capsule{k}"),
            rr.CylinderObstacle(c, u, rng.uniform(0.01, 0.08), rng.uniform(0.02, 0.3), name=f"cylinder{k}"),
            rr.HalfSpaceObstacle(u, float(u @ c), name=f"half-space{k}"),
        ]
    return out


def test_the_obstacles_become_the_same_coal_shapes():
    """Each obstacle's coal shape (:func:`obstacle_shape`) measures what redres measures: the
    distance of a coal sphere from it equals redres's capsule distance of a zero-length capsule
    (to 1e-6 m: coal's GJK tolerance; exact for balls and capsules)."""
    import coal

    rng = np.random.default_rng(3)
    worst = 0.0
    for ob in random_obstacles(rng, np.zeros(3), 6):
        shape, M = obstacle_shape(coal, ob)
        T = coal.Transform3s(M[:3, :3], M[:3, 3])
        for _ in range(10):
            p, r = rng.normal(scale=0.25, size=3), 0.02
            res = coal.DistanceResult()
            d = coal.distance(
                coal.Sphere(r), coal.Transform3s(np.eye(3), p), shape, T, coal.DistanceRequest(), res
            )
            mine = float(ob.distance(p, p, r))
            if mine > 1e-3:  # clear: both are the distance (inside, coal's depth is not redres's)
                worst = max(worst, abs(d - mine))
    assert worst < 2e-6, worst


def test_a_half_space_is_measured_from_the_lowest_vertex():
    """coal 3.0's triangle-mesh distance from a half-space over-reports it (by up to 6.3 cm on the
    Panda): the scene measures the hull there, whose lowest point is the mesh's lowest vertex."""
    robot, scene = arm("panda")
    table = rr.HalfSpaceObstacle((0, 0, 1), 0.0)
    for theta in poses(robot, 10, seed=4):
        for link in scene.links:
            lowest = scene.vertices(link, theta)[:, 2].min()
            assert scene.obstacle_distance(link, table, theta) == pytest.approx(lowest, abs=1e-12)


@pytest.mark.parametrize("name", ARMS)
def test_capsule_distances_are_at_most_the_mesh_distances(name):
    """Obstacles of every shape near the arm, some at 1-5 mm of a capsule, and the link pairs of
    the self-collision rule: at random poses the capsules' distance never exceeds the meshes'."""
    robot, scene = arm(name)
    by_link = capsules_by_link(robot, scene)
    rng = np.random.default_rng(7)
    bad = []
    for theta in poses(robot, 6, seed=1):
        link = scene.links[rng.integers(len(scene.links))]
        cap = by_link[link][0]
        a, b = ends(robot, cap, theta)
        obstacles = random_obstacles(rng, 0.5 * (a + b), 2)
        n = np.cross(b - a + 1e-9, rng.normal(size=3))
        n /= np.linalg.norm(n)
        for gap in (0.001, 0.005):  # balls just clear of the capsule's side
            obstacles.append(rr.BallObstacle(0.5 * (a + b) + (cap.radius + 0.03 + gap) * n, 0.03))
        for ob in obstacles:
            for lk in scene.links:
                capsule = min(float(ob.distance(*ends(robot, c, theta), c.radius)) for c in by_link[lk])
                mesh = scene.obstacle_distance(lk, ob, theta)
                if capsule > 0 and capsule > mesh + 1e-6:
                    bad.append((ob.name, lk, capsule, mesh))
    assert not bad, bad[:5]


@pytest.mark.parametrize("name", ARMS)
def test_self_collision_capsules_are_at_most_the_mesh_distances(name):
    from redres.model.world.geometry import capsule_capsule_distance
    from redres.model.world.self_collision import self_collision_pairs

    robot, scene = arm(name)
    pairs = self_collision_pairs(robot, robot.capsules)
    bad = []
    for theta in poses(robot, 4, seed=2):
        for c1, c2 in pairs:
            l1, l2 = (capsule_link(c.name, scene.chain_links) for c in (c1, c2))
            capsule = float(
                capsule_capsule_distance(
                    *ends(robot, c1, theta), c1.radius, *ends(robot, c2, theta), c2.radius
                )
            )
            if capsule > 0:
                mesh = scene.link_distance(l1, l2, theta, geometry="convex")  # <= the meshes' distance
                if capsule > mesh + 1e-6:
                    bad.append((l1, l2, capsule, mesh))
    assert not bad, bad[:5]


# -- check_meshes ----------------------------------------------------------------------------
INFO = {"converged": True, "status": "converged", "message": "zero controls", "solver": "none"}


@cache
def panda_cell():
    """A Panda work cell (a box, a ball, a table under all but the base) and a motion on it: the
    start pose's motion with zero controls (no solve)."""
    robot, _ = arm("panda")
    table = rr.HalfSpaceObstacle(
        (0, 0, 1), 0.0, links=[c.name for c in robot.capsules if c.name != "panda_link0"], name="table"
    )
    box = rr.BoxObstacle(center=(0.5, 0.32, 0.15), half_extents=(0.10, 0.08, 0.15), name="box")
    ball = rr.BallObstacle(center=(0.45, -0.3, 0.35), radius=0.08, name="ball")
    corners = np.array([0.5, 0.0, 0.10]) + np.array(
        [[0.12, 0.08, 0], [-0.12, 0.08, 0], [-0.12, -0.08, 0], [0.12, -0.08, 0]]
    )
    path = rr.PathTask.from_waypoints(corners, period=4.0, closed=True, corners="blend", blend_radius=0.03)
    task = rr.AxisTask(path, axis=(0, 0, 1), direction=(0, 0, -1))
    prob = rr.Problem(robot, task, tf=4.0, N=12, obstacles=(table, box, ball))
    # rr.start_pose(prob, near=rr.examples.PANDA_READY), ~15 s
    theta0 = [
        0.080044057892,
        0.524189629491,
        0.037958498115,
        -1.964987000207,
        -0.031268878707,
        2.488628510741,
        0.785398163397,
    ]
    return prob, rr.Solution.from_controls(prob, np.zeros((prob.N + 1, prob.n - prob.m)), theta0, **INFO)


@pytest.mark.slow  # the Panda cell's problem and verdict measures, ~30 s once
def test_check_meshes_reports_every_obstacle_and_link_pair_beside_the_capsules():
    prob, sol = panda_cell()
    report = check_meshes(sol)
    assert report.samples == prob.N * prob.samples_per_interval + 1
    by_kind = {k: [p for p in report.pairs if p.kind == k] for k in ("obstacle", "self")}
    assert len(by_kind["obstacle"]) == 8 + 8 + 8  # no obstacle acts on the base: no joint moves it
    assert {p.links[0] for p in by_kind["obstacle"] if p.name == "table"} == set(arm("panda")[1].links[1:])
    assert len(by_kind["self"]) == len(prob.obstacle_pairs[-1])  # one link per capsule on the Panda
    for p in report.pairs:  # the capsules are conservative, at the same samples
        assert p.capsule_distance is not None
        assert p.capsule_distance <= p.distance + 1e-6, p
    text = str(report)
    assert (
        "mesh check of panda.urdf" in text
        and "box" in text
        and f"links ({len(prob.obstacle_pairs[-1])} pairs" in text
    )
    assert report["box"].distance == min(p.distance for p in by_kind["obstacle"] if p.name == "box")
    assert report.summary()["pairs"][0]["links"]


@pytest.mark.slow  # the Panda cell's problem and verdict measures, ~30 s once
def test_the_mesh_minimum_is_the_minimum_over_the_samples():
    """The bounded search finds what measuring every sample finds."""
    prob, sol = panda_cell()
    report = check_meshes(sol, rate=10.0)
    _, scene = arm("panda")
    traj = sol.sample(10.0)
    for label in ("box: panda_hand", "ball: panda_link5", "panda_link1 / panda_hand"):
        pair = report[label]
        if pair.kind == "self":
            every = [scene.link_distance(*pair.links, q) for q in traj.q]
        else:
            ob = next(o for o in prob.obstacles if o.name == pair.name)
            every = [scene.obstacle_distance(pair.links[0], ob, q) for q in traj.q]
        assert pair.distance == pytest.approx(min(every), abs=1e-9)
        assert pair.time == pytest.approx(traj.t[int(np.argmin(every))])


@pytest.mark.slow  # the Panda cell's problem and verdict measures, ~30 s once
def test_a_margin_fails_the_close_pairs_and_convex_hulls_are_closer():
    _, sol = panda_cell()
    mesh = check_meshes(sol)
    closest = min(p.distance for p in mesh.pairs)
    strict = check_meshes(sol, margin=closest + 0.01)
    assert not strict.passed and strict.failed and "FAILED" in str(strict)
    hulls = check_meshes(sol, geometry="convex")
    for a, b in zip(mesh.pairs, hulls.pairs, strict=True):
        assert b.distance <= a.distance + 1e-6


@pytest.mark.slow  # the Panda cell's problem and verdict measures, ~30 s once
def test_an_srdf_adds_the_pairs_it_does_not_disable(tmp_path):
    _, sol = panda_cell()
    srdf = tmp_path / "panda.srdf"
    srdf.write_text(
        '<robot name="panda"><disable_collisions link1="panda_link0" link2="panda_link1" reason="Adjacent"/>'
        "</robot>"
    )
    report = check_meshes(sol, srdf=srdf)
    labels = {p.label for p in report.pairs}
    assert "panda_link0 / panda_leftfinger" in labels  # the fingers, which have no capsules
    assert "panda_link0 / panda_link1" not in labels
    assert report["panda_link0 / panda_leftfinger"].capsule_distance is None


def test_check_meshes_refuses_what_it_cannot_measure(monkeypatch):
    dh = rr.examples.panda_problem(N=4)
    dh_sol = rr.Solution.from_controls(dh, np.zeros((dh.N + 1, dh.n - dh.m)), **INFO)
    with pytest.raises(rr.InvalidOptionError, match="geometry"):
        check_meshes(dh_sol, geometry="hull")
    with pytest.raises(rr.InvalidOptionError, match="margin"):
        check_meshes(dh_sol, margin=-1)
    with pytest.raises(rr.InvalidProblemError, match="read from a URDF"):
        check_meshes(dh_sol)
    text = rr.SerialChain.from_urdf(rr.examples.robot_urdf("ur5").read_text(), end_effector="tool0")
    with pytest.raises(rr.InvalidProblemError, match="pass urdf="):
        MeshScene(text)
    robot, _ = arm("panda")
    monkeypatch.setitem(sys.modules, "pinocchio", None)  # as if it were not installed
    with pytest.raises(rr.MissingDependencyError, match=r"redres\[robots\]"):
        MeshScene(robot)


@pytest.mark.slow  # one feasible solve of the Panda cell, ~60 s
def test_a_solved_work_cell_is_clear_on_the_meshes_by_more_than_on_the_capsules():
    """The verdict's capsule distances against coal's on a solved motion (N = 24). Measured: the
    box 2.8 mm from the capsules, 43.9 mm from the meshes; the ball 65.9 / 94.7 mm; the table
    132.9 / 137.4 mm; the closest link pair (link5 / link7) 3.6 / 21.6 mm."""
    prob, _ = panda_cell()
    prob = prob.replace(N=24)
    sol = rr.solve_feasible(prob, theta0=panda_cell_start())
    assert sol.feasible
    report = check_meshes(sol)
    assert report.passed
    measured = measure_verdict_distances(sol)
    for name in measured:
        pairs = [p for p in report.pairs if p.name == name]
        assert min(p.capsule_distance for p in pairs) == pytest.approx(
            measured[name], abs=1e-9
        )  # the verdict's
        assert all(p.capsule_distance <= p.distance for p in pairs)


def panda_cell_start():
    """``rr.start_pose(prob, near=rr.examples.PANDA_READY)`` of the cell (~15 s)."""
    return [
        0.080044057892,
        0.524189629491,
        0.037958498115,
        -1.964987000207,
        -0.031268878707,
        2.488628510741,
        0.785398163397,
    ]


def measure_verdict_distances(sol) -> dict[str, float]:
    """Each obstacle's smallest capsule distance at the verdict's instants (minus its deepest
    penetration, from the verdict's measurement)."""
    m, prob = sol.measurement, sol.problem
    out, row = {}, 0
    for ob, pairs in zip(prob.obstacles, prob.obstacle_pairs, strict=True):
        out[ob.name] = float(-m.depth[row : row + len(pairs)].max())
        row += len(pairs)
    return out
