"""A URDF's ``<collision>`` primitives as link capsules, and ``from_urdf(tool=...)``.

Checked against pinocchio's forward kinematics of the link frames (skipped without ``pin``) and
against points sampled on the primitives' surfaces here.
"""

from __future__ import annotations

import importlib.metadata
import sys
from pathlib import Path

import numpy as np
import pytest

import redres as rr
from redres.model.robots.urdf import rpy_matrix

#: A 3-dof spatial arm with one primitive of each kind (box, cylinder, capsule, sphere), each with
#: an <origin> that moves and turns it in its link frame.
ARM = """<robot name="prims">
  <link name="base"><collision><origin xyz="0 0 0.05"/>
    <geometry><box size="0.3 0.2 0.1"/></geometry></collision></link>
  <link name="l1"><collision><origin xyz="0 0 0.15" rpy="0.1 0 0"/>
    <geometry><cylinder radius="0.05" length="0.3"/></geometry></collision></link>
  <link name="l2"><collision><origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
    <geometry><capsule radius="0.04" length="0.4"/></geometry></collision></link>
  <link name="l3"><collision><origin xyz="0.1 0.02 0"/>
    <geometry><sphere radius="0.03"/></geometry></collision>
    <visual><geometry><mesh filename="package://nowhere/hand.stl"/></geometry></visual></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
</robot>"""

#: link -> (kind, dims, xyz, rpy) as written in ARM.
PRIMITIVES = {
    "base": ("box", (0.3, 0.2, 0.1), (0, 0, 0.05), (0, 0, 0)),
    "l1": ("cylinder", (0.05, 0.3), (0, 0, 0.15), (0.1, 0, 0)),
    "l2": ("capsule", (0.04, 0.4), (0.2, 0, 0), (0, np.pi / 2, 0)),
    "l3": ("sphere", (0.03,), (0.1, 0.02, 0), (0, 0, 0)),
}


def _surface(kind, dims, rng, k=4000):
    """Points on a primitive's surface in its own frame (k, 3): random and its corners/rims."""
    u = rng.normal(size=(k, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    if kind == "sphere":
        return dims[0] * u
    if kind == "box":
        h = np.asarray(dims) / 2
        P = rng.uniform(-h, h, size=(k, 3))
        face = rng.integers(0, 3, k)
        P[np.arange(k), face] = np.sign(rng.uniform(-1, 1, k)) * h[face]
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
        return np.vstack([P, corners])
    r, length = dims
    phi = rng.uniform(0, 2 * np.pi, k)
    z = rng.uniform(-length / 2, length / 2, k)
    ring = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    if kind == "cylinder":  # rims and discs
        rim = np.column_stack([r * np.cos(phi), r * np.sin(phi), np.sign(z) * length / 2])
        return np.vstack([ring, rim])
    caps = r * u + np.outer(np.sign(u[:, 2]), [0, 0, length / 2])
    return np.vstack([ring, caps])


def _segment_distance(P, a, b):
    ab = b - a
    s = np.clip((P - a) @ ab / max(ab @ ab, 1e-300), 0, 1)
    return np.linalg.norm(P - (a + s[:, None] * ab), axis=1)


def _placement(xyz, rpy):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rpy_matrix(rpy), xyz
    return T


def test_collision_primitives_become_enclosing_capsules_at_pinocchios_link_frames():
    pin = pytest.importorskip("pinocchio")
    robot = rr.SerialChain.from_urdf(ARM, end_effector="l3", collision=True)
    assert [c.name for c in robot.capsules] == ["base", "l1", "l2", "l3"]
    model = pin.buildModelFromXML(ARM)
    data = model.createData()
    rng = np.random.default_rng(3)
    local = {link: _surface(kind, dims, rng) for link, (kind, dims, _, _) in PRIMITIVES.items()}
    for _ in range(5):
        th = rng.uniform(-3, 3, 3)
        pin.framesForwardKinematics(model, data, th)
        for cap in robot.capsules:
            kind, dims, xyz, rpy = PRIMITIVES[cap.name]
            T = data.oMf[model.getFrameId(cap.name)].homogeneous @ _placement(xyz, rpy)
            a, b = (robot.point(p, th) for p in cap.points)
            surface = local[cap.name] @ T[:3, :3].T + T[:3, 3]
            d = _segment_distance(surface, a, b)
            # it encloses the primitive and touches it (rims, corners or caps)
            assert d.max() <= cap.radius + 1e-9 and d.max() >= cap.radius - 2e-3
            # on the primitive's axis, centered on it
            np.testing.assert_allclose((a + b) / 2, T[:3, 3], atol=1e-12)
            if kind in ("capsule", "sphere"):  # exact: the capsule itself, the ball itself
                half = dims[1] / 2 if kind == "capsule" else 0.0
                np.testing.assert_allclose(
                    b - a, 2 * half * T[:3, 2] * np.sign((b - a) @ T[:3, 2] or 1), atol=1e-12
                )
                assert cap.radius == dims[0]
    radii = {c.name: c.radius for c in robot.capsules}
    # the cylinder's smallest capsule on its axis is a little wider than the cylinder; the box's
    # lies along its longest side, wider than the half-diagonal of its cross-section, narrower
    # than its circumscribed ball
    assert 0.05 < radii["l1"] < 0.051
    assert np.hypot(0.1, 0.05) <= radii["base"] < np.linalg.norm([0.15, 0.1, 0.05])


def test_the_capsule_ends_are_points_but_not_chain_points():
    robot = rr.SerialChain.from_urdf(ARM, end_effector="l3", collision=True)
    th = np.array([0.2, -0.4, 0.9])
    assert list(robot.points(th)) == ["joint1", "joint2", "joint3", "ee"]
    ends = [p for c in robot.capsules for p in c.points]
    assert list(robot.points(th, volumes=True)) == ["joint1", "joint2", "joint3", "ee", *ends]
    assert rr.SerialChain.from_urdf(ARM, end_effector="l3").capsules == ()


def test_franka_collision_urdfs_capped_cylinders_are_one_capsule_each():
    """panda_collision.urdf writes each link as a cylinder with a sphere on each end: the capsule
    is the segment between the spheres' centers, at pinocchio's link frames."""
    pin = pytest.importorskip("pinocchio")
    path = _robots_dir() / "panda_description/urdf/panda_collision.urdf"
    robot = rr.SerialChain.from_urdf(path, end_effector="panda_hand_tcp", collision=True)
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    from redres.model.robots import urdf

    source = urdf.load(path)
    th = np.array([0.3, -0.5, 0.2, -2.0, 0.4, 1.6, -0.7])
    pin.framesForwardKinematics(model, data, np.concatenate([th, np.zeros(model.nq - 7)]))
    assert len(robot.capsules) == 11  # link0..link7 (links 5 and 7 have two), the hand
    for cap in robot.capsules:
        link = cap.name.rsplit("_", 1)[0] if cap.name[-2] == "_" else cap.name
        spheres = [c for c in source.collisions(link) if c.kind == "sphere"]
        T = data.oMf[model.getFrameId(link)].homogeneous
        centers = [T[:3, :3] @ s.origin[:3, 3] + T[:3, 3] for s in spheres]
        a, b = (robot.point(p, th) for p in cap.points)
        assert min(np.linalg.norm(a - c) for c in centers) < 1e-12
        assert min(np.linalg.norm(b - c) for c in centers) < 1e-12
        assert cap.radius >= max(s.dims[0] for s in spheres) - 1e-12 or len(spheres) > 2
    assert {c.radius for c in robot.capsules if c.name in ("panda_link1", "panda_link2")} == {0.09}


@pytest.mark.slow  # the always-touching pairs from 200 poses, ~2.5 s
def test_a_problem_takes_the_robots_capsules_and_keeps_them_apart():
    path = _robots_dir() / "panda_description/urdf/panda_collision.urdf"
    robot = rr.SerialChain.from_urdf(path, end_effector="panda_hand_tcp", collision=True)
    task = rr.Circle(center=(0.5, 0.0, 0.4), radius=0.05, period=1.0)
    pb = rr.Problem(robot, task, N=4, boundary="natural")
    assert pb.capsules == robot.capsules
    pairs = dict(zip([ob.name for ob in pb.obstacles], pb.obstacle_pairs, strict=True))["self_collision"]
    assert 0 < len(pairs) <= 11 * 10 // 2 - 10  # adjacent capsules left out
    assert "capsules panda_link0-panda_link2" in pairs and "capsules panda_link1-panda_link2" not in pairs
    assert rr.Problem(robot, task, N=4, capsules=[], boundary="natural").capsules == ()


def test_mesh_collision_geometry_is_named_or_needs_trimesh(monkeypatch, tmp_path):
    path = _robots_dir() / "ur_description/urdf/ur5_robot.urdf"
    with pytest.warns(UserWarning, match=r"7 link\(s\) with mesh collision geometry.*shoulder_link"):
        robot = rr.SerialChain.from_urdf(path, end_effector="tool0", collision=True)
    assert [c.name for c in robot.capsules] == ["ee_link"]  # its one primitive: a 1 cm box
    monkeypatch.setitem(sys.modules, "trimesh", None)  # as if it were not installed
    fitted = rr.SerialChain.from_urdf(path, end_effector="tool0", collision="mesh")  # STL: read by redres
    assert len(fitted.capsules) == 8
    (tmp_path / "cube.obj").write_text("v 0 0 0\nv 0.1 0 0\nv 0 0.1 0\nf 1 2 3\n")
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(MESH_ARM.replace("FILENAME", "cube.obj").replace("SCALE", "1 1 1"))
    with pytest.raises(rr.MissingDependencyError, match=r"pip install 'redres\[collision\]'"):
        rr.SerialChain.from_urdf(urdf, end_effector="tip", collision="mesh")  # an OBJ: trimesh's


def test_stl_meshes_are_read_without_trimesh_and_give_trimeshs_vertices(tmp_path):
    """Before: every mesh went through trimesh (and the scipy it imports, about a second)."""
    import subprocess

    trimesh = pytest.importorskip("trimesh")
    from redres.model.robots.urdf.stl import stl_vertices

    robots = _robots_dir()
    for mesh in (
        "panda_description/meshes/collision/link0.stl",  # binary
        "ur_description/meshes/ur3/collision/upperarm.stl",  # 6 vertices within 1e-8 of another
    ):
        data = (robots / mesh).read_bytes()
        ours = np.unique(stl_vertices(data), axis=0)
        theirs = np.unique(np.asarray(trimesh.load(robots / mesh, force="mesh").vertices), axis=0)
        np.testing.assert_array_equal(ours, theirs)  # the capsule fit sees the same points
    V = stl_vertices(CUBE_STL.encode())  # ASCII: 6 distinct vertices, in file order
    np.testing.assert_array_equal(V[:3], [[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]])
    assert V.shape == (6, 3)
    (tmp_path / "broken.stl").write_text(CUBE_STL.replace("vertex 0 0 0\n", "", 1))
    with pytest.raises(rr.FileFormatError, match=r"broken\.stl': not a STL mesh redres can read .*5 vertex"):
        _mesh_arm(tmp_path, "broken.stl")
    code = (
        "import sys, redres as rr; r = rr.examples.robot('panda', collision='mesh'); "
        "print(len(r.capsules), 'trimesh' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.stdout.split() == ["9", "False"], out.stderr  # the Panda's chain meshes are STL: no trimesh


def test_mesh_collision_geometry_is_fitted_by_capsules_that_hold_every_vertex():
    """UR5's STL collision meshes, placed by pinocchio's own collision model, inside the capsules."""
    pin = pytest.importorskip("pinocchio")
    trimesh = pytest.importorskip("trimesh")
    path = _robots_dir() / "ur_description/urdf/ur5_robot.urdf"
    robot = rr.SerialChain.from_urdf(path, end_effector="tool0", collision="mesh")
    caps = {c.name: c for c in robot.capsules}
    assert list(caps)[:7] == [
        "base_link", "shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link", "wrist_2_link",
        "wrist_3_link",
    ]  # fmt: skip
    model = pin.buildModelFromUrdf(str(path))
    geometry = pin.buildGeomFromUrdf(
        model, str(path), pin.GeometryType.COLLISION, package_dirs=[str(path.parents[4])]
    )
    data, gdata = model.createData(), geometry.createData()
    th = np.array([0.4, -1.1, 1.3, -0.6, 1.2, 0.3])
    pin.updateGeometryPlacements(model, data, geometry, gdata, th)
    for k, g in enumerate(geometry.geometryObjects):
        if not g.meshPath.endswith(".stl"):
            continue
        cap = caps[model.frames[g.parentFrame].name]
        V = np.asarray(trimesh.load(g.meshPath, force="mesh").vertices) * g.meshScale
        P = V @ gdata.oMg[k].rotation.T + gdata.oMg[k].translation
        d = _segment_distance(P, *(robot.point(p, th) for p in cap.points))
        assert d.max() <= cap.radius + 1e-9 and d.max() >= cap.radius - 1e-9  # holds them, touches one
        assert 0.03 < cap.radius < 0.09


def test_a_malformed_collision_element_is_refused_naming_the_link():
    for geometry, message in (
        ('<cylinder radius="0.1"/>', r"link 'l2'.*<cylinder> needs radius, length >= 0"),
        ('<box size="1 2"/>', r"<box> size must be 3 finite number"),
        ('<sphere radius="-1"/>', r"<sphere> needs radius >= 0"),
        ("", r"must hold one <geometry> with one of"),
    ):
        xml = ARM.replace('<capsule radius="0.04" length="0.4"/>', geometry)
        with pytest.raises(rr.FileFormatError, match=message):
            rr.SerialChain.from_urdf(xml, end_effector="l3", collision=True)


def test_a_bad_collision_argument_or_tool_is_refused():
    with pytest.raises(rr.InvalidProblemError, match="collision must be False, True or 'mesh'"):
        rr.SerialChain.from_urdf(ARM, end_effector="l3", collision="yes")
    with pytest.raises(rr.InvalidProblemError, match="tool must be a rigid transform"):
        rr.SerialChain.from_urdf(ARM, end_effector="l3", tool=2 * np.eye(4))
    with pytest.raises(rr.InvalidProblemError, match="tool must be a 4x4"):
        rr.SerialChain.from_urdf(ARM, end_effector="l3", tool=np.eye(3))


# -- the tool -------------------------------------------------------------------------------
def _robots_dir() -> Path:
    pytest.importorskip("pinocchio")
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    path = Path(dist.locate_file("cmeel.prefix/share/example-robot-data/robots"))
    if not path.is_dir():
        pytest.skip(f"example-robot-data has no robots directory at {path}")
    return path


def test_a_tool_transform_follows_pinocchios_flange_frame():
    pin = pytest.importorskip("pinocchio")
    path = _robots_dir() / "ur_description/urdf/ur5_robot.urdf"
    xyz, rpy = (0.01, -0.02, 0.15), (0.2, -0.3, 0.5)
    tool = _placement(xyz, rpy)
    robot = rr.SerialChain.from_urdf(path, end_effector="tool0", tool=(xyz, rpy))
    same = rr.SerialChain.from_urdf(path, end_effector="tool0", tool=tool)
    model = pin.buildModelFromUrdf(str(path))
    flange = model.getFrameId("tool0")
    f = model.frames[flange]
    model.addFrame(
        pin.Frame("tcp", f.parentJoint, flange, f.placement * pin.SE3(tool), pin.FrameType.OP_FRAME)
    )
    data = model.createData()
    tcp = model.getFrameId("tcp")
    rng = np.random.default_rng(5)
    for _ in range(8):
        th = rng.uniform(-np.pi, np.pi, 6)
        pin.framesForwardKinematics(model, data, th)
        np.testing.assert_allclose(robot.transform(th), data.oMf[tcp].homogeneous, atol=1e-12)
        np.testing.assert_allclose(same.transform(th), robot.transform(th), atol=1e-15)
        np.testing.assert_allclose(robot.point("flange", th), data.oMf[flange].translation, atol=1e-12)
        J = pin.computeFrameJacobian(model, data, th, tcp, pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(robot.jacobian(th), J[:3], atol=1e-12)
    # the link name tool0 is the flange's alias; ee is the tool point
    assert robot.point("tool0", th) == pytest.approx(robot.point("flange", th), abs=0)
    offset = np.linalg.norm(robot.point("ee", th) - robot.point("flange", th))
    assert offset == pytest.approx(np.linalg.norm(xyz), abs=1e-12)


#: A 1-dof arm whose link's collision is the mesh FILENAME (scaled by SCALE).
MESH_ARM = """<robot name="meshy">
  <link name="base"/>
  <link name="l1"><collision><geometry><mesh filename="FILENAME" scale="SCALE"/></geometry></collision></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
  <joint name="j2" type="fixed"><parent link="l1"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
</robot>"""

CUBE_STL = (
    "solid c\n"
    + "".join(
        f"facet normal 0 0 1\nouter loop\nvertex {a}\nvertex {b}\nvertex {c}\nendloop\nendfacet\n"
        for a, b, c in [("0 0 0", "0.1 0 0", "0 0.1 0"), ("0 0 0.2", "0.1 0 0.2", "0 0.1 0.2")]
    )
    + "endsolid c\n"
)


def _mesh_arm(folder: Path, filename: str, scale: str = "1 1 1", **options):
    pytest.importorskip("trimesh")
    urdf = folder / "arm.urdf"
    urdf.write_text(MESH_ARM.replace("FILENAME", filename).replace("SCALE", scale))
    return rr.SerialChain.from_urdf(urdf, end_effector="tip", collision="mesh", **options)


def test_a_mesh_inside_the_urdfs_folder_or_a_package_dir_is_read(tmp_path):
    (tmp_path / "cube.stl").write_text(CUBE_STL)
    assert _mesh_arm(tmp_path, "cube.stl").capsules[0].name == "l1"
    assert _mesh_arm(tmp_path, f"file://{tmp_path / 'cube.stl'}").capsules[0].radius > 0
    pkg = tmp_path / "elsewhere" / "my_robot" / "meshes"
    pkg.mkdir(parents=True)
    (pkg / "cube.stl").write_text(CUBE_STL)
    urdf_dir = tmp_path / "urdf"
    urdf_dir.mkdir()
    robot = _mesh_arm(urdf_dir, "package://my_robot/meshes/cube.stl", package_dirs=tmp_path / "elsewhere")
    assert robot.capsules[0].radius > 0


@pytest.mark.parametrize(
    ("filename", "message"),
    [
        ("/etc/passwd", r"mesh '/etc/passwd' is '/etc/passwd', outside the URDF's folder and package_dirs"),
        ("file:///etc/shadow", r"is '/etc/shadow', outside the URDF's folder .*pass package_dirs=\['/etc'\]"),
        ("../outside.stl", r"outside\.stl', outside the URDF's folder"),
        ("package://robot/../../../etc/passwd", r"a package:// path must be .* without '\.\.'"),
        ("package://../etc/passwd", r"a package:// path must be"),
        ("link.stl", r"mesh 'link\.stl' is '/etc/passwd', outside"),  # a symbolic link out of the folder
    ],
)
def test_a_mesh_outside_the_urdfs_folder_and_packages_is_not_read(tmp_path, filename, message):
    """Before: /etc/passwd, file:///etc/shadow and package:// traversal were read."""
    folder = tmp_path / "robot"
    folder.mkdir()
    (tmp_path / "outside.stl").write_text(CUBE_STL)
    (folder / "link.stl").symlink_to("/etc/passwd")
    with pytest.raises(rr.FileAccessError, match=message):
        _mesh_arm(folder, filename)


def test_archives_fifos_and_large_meshes_are_refused_before_they_are_parsed(tmp_path, monkeypatch):
    """Before: a 6.8 MB .zip holding a 2 GB STL was decompressed into 3.9 GB of RAM."""
    import os
    import zipfile

    import trimesh

    from redres.model.robots.urdf import collision

    monkeypatch.setattr(trimesh, "load", lambda *a, **k: pytest.fail("trimesh parsed a refused mesh"))
    with zipfile.ZipFile(tmp_path / "bomb.zip", "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("huge.stl", CUBE_STL * 100)
    (tmp_path / "bomb.stl").write_bytes((tmp_path / "bomb.zip").read_bytes())
    with pytest.raises(rr.FileFormatError, match=r"'\.zip' is not a mesh format redres reads \(\.stl, \.obj"):
        _mesh_arm(tmp_path, "bomb.zip")
    with pytest.raises(rr.FileFormatError, match=r"bomb\.stl' is a compressed archive, not a STL file"):
        _mesh_arm(tmp_path, "bomb.stl")
    os.mkfifo(tmp_path / "pipe.stl")
    with pytest.raises(rr.FileAccessError, match=r"pipe\.stl', which is not a regular file"):
        _mesh_arm(tmp_path, "pipe.stl")  # never opened: a FIFO would block
    (tmp_path / "big.stl").write_text(CUBE_STL * 20)
    monkeypatch.setattr(collision, "MAX_MESH_BYTES", 4096)
    with pytest.raises(
        rr.FileFormatError, match=r"big\.stl' is 0\.0 MiB, more than MAX_MESH_BYTES .*simplify it"
    ):
        _mesh_arm(tmp_path, "big.stl")


def test_unreadable_meshes_and_overflowing_scales_are_clear_errors(tmp_path):
    """Before: "No module named charset_normalizer" and a LinAlgError of a 1e300 scale."""
    (tmp_path / "noise.stl").write_bytes(bytes(range(256)) * 7)
    with pytest.raises(
        rr.FileFormatError, match=r"noise\.stl' is not a STL file: its bytes are neither a binary"
    ):
        _mesh_arm(tmp_path, "noise.stl")
    (tmp_path / "noise.obj").write_bytes(b"v 0 0 0\n\xff\xfe\x00")
    with pytest.raises(rr.FileFormatError, match=r"noise\.obj' is not a OBJ file: .*UTF-8 text \(byte 8\)"):
        _mesh_arm(tmp_path, "noise.obj")
    (tmp_path / "cube.stl").write_text(CUBE_STL)
    with pytest.raises(
        rr.InvalidProblemError,
        match=r"cube\.stl.: its vertices times scale=\[1e\+300.*reach 2e\+299 m, beyond MAX_COLLISION_EXTENT",
    ):
        _mesh_arm(tmp_path, "cube.stl", scale="1e300 1e300 1e300")
