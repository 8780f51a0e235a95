"""URDFs as shipped: the native reader (redres.model.robots.urdf) and SerialChain.from_urdf.

The fixtures under tests/data/urdf/ are checked against an independent product of 4×4
transforms written here; the arms of example-robot-data are checked against pinocchio (both
skipped when the packages are missing: ``pip install 'redres[robots]'``).
"""

from __future__ import annotations

import importlib.metadata
import json
import re
import time
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import redres as rr
from redres.model.robots import urdf

DATA = Path(__file__).parent / "data" / "urdf"
ROS_ARM = DATA / "ros_arm.urdf"
LIMITS = DATA / "limits.urdf"
HALF_PI = np.pi / 2


# -- an independent forward kinematics ---------------------------------------------------
def _rpy(r, p, y):
    def rx(a):
        return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])

    def ry(a):
        return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])

    def rz(a):
        return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])

    return rz(y) @ ry(p) @ rx(r)


def _T(R=None, p=(0.0, 0.0, 0.0)):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.eye(3) if R is None else R, p
    return T


def _axis_angle(a, q):
    """exp(q [a]×) by the matrix exponential's series, to double precision (not Rodrigues)."""
    a = np.asarray(a, float) / np.linalg.norm(a)
    K = q * np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    R, term = np.eye(3), np.eye(3)
    for k in range(1, 40):
        term = term @ K / k
        R = R + term
    return R


#: ros_arm.urdf from world to tool: (type, xyz, rpy, axis) per joint, as written in the file.
ROS_ARM_PATH = [
    ("fixed", (0.1, -0.2, 0.05), (0, 0, 0.3), None),
    ("revolute", (0, 0, 0.3), (0, 0, 0), (0, 0, 1)),
    ("fixed", (0.05, 0, 0.1), (HALF_PI, 0, 0), None),
    ("revolute", (0, 0.02, 0), (0.1, 0.2, 0.3), (0, 1, 1)),
    ("prismatic", (0.4, 0, 0), (0, 0, 0), (1, 0, 0)),
    ("fixed", (0, 0, 0), (0, 0, HALF_PI), None),
    ("revolute", (0.1, 0, 0), (-0.4, 0.5, -0.6), (1, 0, 0)),  # no <axis>: the default
    ("fixed", (0, 0, 0.08), (0, HALF_PI, 0), None),
]

#: limits.urdf from base to tip.
LIMITS_PATH = [
    ("revolute", (0, 0, 0.2), (0, 0, 0), (0, 0, 1)),  # continuous
    ("revolute", (0, 0, 0.3), (0, 0.3, 0), (0, 1, 0)),
    ("revolute", (0.25, 0, 0), (0, 0, 0), (1, 0, 0)),
    ("revolute", (0.1, 0, 0), (0, 0, 0), (0, 0, 1)),
    ("revolute", (0.05, 0, 0), (0, 0, 0), (0, 1, 0)),
    ("fixed", (0.05, 0, 0), (0, 0, 0), None),
]


def _reference(path, theta):
    """Joint frames, end frame, and the geometric Jacobian (6, n) of a path, by numpy."""
    T, frames, axes, kinds = np.eye(4), [], [], []
    k = 0
    for kind, xyz, rpy, axis in path:
        T = T @ _T(_rpy(*rpy), xyz)
        if kind == "fixed":
            continue
        a = np.asarray(axis, float) / np.linalg.norm(axis)
        axes.append(T[:3, :3] @ a)
        kinds.append(kind)
        T = T @ (_T(p=a * theta[k]) if kind == "prismatic" else _T(_axis_angle(a, theta[k])))
        frames.append(T)
        k += 1
    p = T[:3, 3]
    J = np.zeros((6, k))
    for i, (F, z, kind) in enumerate(zip(frames, axes, kinds, strict=True)):
        J[:3, i] = z if kind == "prismatic" else np.cross(z, p - F[:3, 3])
        J[3:, i] = 0 if kind == "prismatic" else z
    return frames, T, J


def _angular_jacobian(chain):
    """The geometric angular Jacobian (3, n) of a chain, from its rotation R(θ): [ω_i]× = ∂R/∂θ_i Rᵀ."""
    th = ca.SX.sym("theta", chain.n)
    R = chain.rotation(th)
    cols = []
    for i in range(chain.n):
        W = ca.jacobian(ca.vec(R), th[i]).reshape((3, 3)) @ R.T
        cols.append(ca.vertcat(W[2, 1], W[0, 2], W[1, 0]))
    f = ca.Function("Jw", [th], [ca.horzcat(*cols)])
    return lambda theta: np.array(f(theta), dtype=float)


def _check_against(chain, path, rng, lo, hi, trials=10, tol=1e-12):
    Jw = _angular_jacobian(chain)
    for _ in range(trials):
        th = rng.uniform(lo, hi)
        frames, T, J = _reference(path, th)
        np.testing.assert_allclose(chain.transform(th), T, rtol=0, atol=tol)
        np.testing.assert_allclose(chain.forward_kinematics(th), T[:3, 3], rtol=0, atol=tol)
        np.testing.assert_allclose(chain.rotation(th), T[:3, :3], rtol=0, atol=tol)
        for i, F in enumerate(frames):
            np.testing.assert_allclose(chain.point(f"joint{i + 1}", th), F[:3, 3], rtol=0, atol=tol)
        np.testing.assert_allclose(chain.jacobian(th), J[:3], rtol=0, atol=tol)
        np.testing.assert_allclose(Jw(th), J[3:], rtol=0, atol=tol)


# -- the fixtures ----------------------------------------------------------------------------
def test_a_ros_description_loads_as_shipped_and_matches_a_product_of_transforms(capfd):
    chain = rr.SerialChain.from_urdf(ROS_ARM, end_effector="tool")
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # nothing printed while parsing
    assert chain.n == 4 and chain.dim == 3 and chain.name == "ros_arm"
    assert [j.name for j in chain.urdf.movable] == [
        "shoulder_pan",
        "shoulder_lift",
        "forearm_slide",
        "wrist_roll",
    ]
    assert chain.urdf.root == "world"
    # the <transmission>/<ros2_control> <joint> entries are not joints
    assert "gripper_virtual_joint" not in urdf.load(ROS_ARM).joints
    np.testing.assert_array_equal(chain.joint_limits[0], [-2.9, -1.5, 0.0, -3.0])
    np.testing.assert_array_equal(chain.joint_limits[1], [2.9, 1.5, 0.2, 3.0])
    np.testing.assert_array_equal(chain.velocity_limits[1], [2.0, 1.5, 0.5, 3.0])
    _check_against(chain, ROS_ARM_PATH, np.random.default_rng(1), *chain.joint_limits)


def test_link_and_joint_names_are_aliases_of_the_points_they_sit_at():
    chain = rr.SerialChain.from_urdf(ROS_ARM, end_effector="tool")
    th = np.array([0.3, -0.7, 0.12, 1.1])
    at = {
        "shoulder": "joint1",
        "shoulder_pan": "joint1",
        "upper_arm": "joint2",
        "shoulder_lift": "joint2",
        "forearm": "joint3",
        "forearm_flange": "joint3",  # a fixed joint with no translation: the same point
        "wrist": "joint4",
        "wrist_roll": "joint4",
        "tool": "ee",
        "link2_end": "joint3",
    }
    for alias, point in at.items():
        np.testing.assert_array_equal(chain.point(alias, th), chain.point(point, th))
    for name in ("world", "base_link", "shoulder_mount"):  # not at any point
        assert name not in chain.point_names
    with pytest.raises(rr.UnknownPointError, match="shoulder_mount"):
        chain.point("shoulder_mount", th)


def test_a_urdf_given_as_an_xml_string_is_the_same_chain():
    text = ROS_ARM.read_text()
    a = rr.SerialChain.from_urdf(ROS_ARM, end_effector="tool")
    b = rr.SerialChain.from_urdf("\n  " + text, end_effector="tool")
    c = rr.SerialChain.from_urdf(str(ROS_ARM), end_effector="tool")
    th = np.array([0.3, -0.7, 0.12, 1.1])
    np.testing.assert_array_equal(a.transform(th), b.transform(th))
    np.testing.assert_array_equal(a.transform(th), c.transform(th))


def test_the_root_link_is_honored():
    whole = rr.SerialChain.from_urdf(ROS_ARM, end_effector="tool")
    base = rr.SerialChain.from_urdf(ROS_ARM, end_effector="tool", root="base_link")
    sub = rr.SerialChain.from_urdf(ROS_ARM, end_effector="tool", root="upper_arm")
    assert base.n == 4 and sub.n == 2
    assert [j.name for j in sub.urdf.movable] == ["forearm_slide", "wrist_roll"]
    rng = np.random.default_rng(2)
    world_to_base = _T(_rpy(0, 0, 0.3), (0.1, -0.2, 0.05))
    for _ in range(5):
        th = rng.uniform(*whole.joint_limits)
        np.testing.assert_allclose(world_to_base @ base.transform(th), whole.transform(th), atol=1e-12)
        frames, _, _ = _reference(ROS_ARM_PATH, th)
        np.testing.assert_allclose(frames[1] @ sub.transform(th[2:]), whole.transform(th), atol=1e-12)
    with pytest.raises(rr.InvalidProblemError, match="'finger_left' is not above 'tool'"):
        rr.SerialChain.from_urdf(ROS_ARM, end_effector="tool", root="finger_left")
    with pytest.raises(rr.UnknownPointError, match=r"no point 'nowhere'.*base_link"):
        rr.SerialChain.from_urdf(ROS_ARM, end_effector="tool", root="nowhere")


def test_continuous_joints_and_partial_limits_keep_what_they_have():
    chain = urdf.load(LIMITS).chain("tip")
    lo, hi = chain.position_limits()
    np.testing.assert_array_equal(lo, [-np.inf, -np.inf, -1.0, -2.0, -np.inf])  # continuous: none
    np.testing.assert_array_equal(hi, [np.inf, np.inf, np.inf, 2.0, np.inf])
    vlo, vhi = chain.velocity_limits()
    np.testing.assert_array_equal(vhi, [4.0, 2.0, 1.0, np.inf, np.inf])
    np.testing.assert_array_equal(vlo, -vhi)
    # the Robot keeps them as they are: ±inf where a joint has no limit on a side
    kept = rr.SerialChain.from_urdf(LIMITS, end_effector="tip")
    np.testing.assert_array_equal(kept.joint_limits[0], lo)
    np.testing.assert_array_equal(kept.joint_limits[1], hi)
    np.testing.assert_array_equal(kept.velocity_limits[0], vlo)
    np.testing.assert_array_equal(kept.velocity_limits[1], vhi)
    assert rr.SerialChain.from_urdf(LIMITS, end_effector="tip", joint_limits=False).joint_limits is None
    # limits given to from_urdf replace the URDF's
    arm = rr.SerialChain.from_urdf(
        LIMITS, end_effector="tip", joint_limits=(-3.0, 3.0), velocity_limits=False
    )
    assert arm.velocity_limits is None
    np.testing.assert_array_equal(arm.joint_limits[1], np.full(5, 3.0))
    _check_against(arm, LIMITS_PATH, np.random.default_rng(3), np.full(5, -np.pi), np.full(5, np.pi))
    # spin and elbow: no position limit on either (none), a velocity limit on both
    two = rr.SerialChain.from_urdf(LIMITS, end_effector="l2")
    assert two.joint_limits is None
    np.testing.assert_array_equal(two.velocity_limits[1], [4.0, 2.0])


def _continuous_panda(tmp_path: Path) -> rr.SerialChain:
    """The DH Panda written as a URDF, with joints 1 and 7 made continuous (no position limits)."""
    path = rr.examples.panda().to_urdf(tmp_path / "panda.urdf")
    text = path.read_text()
    for j in ("joint1", "joint7"):
        text = text.replace(f'<joint name="{j}" type="revolute">', f'<joint name="{j}" type="continuous">')
    assert text.count('type="continuous"') == 2
    return rr.SerialChain.from_urdf(text, end_effector="ee")


def test_continuous_joints_of_a_panda_have_no_limits_and_the_problem_keeps_its_rows(tmp_path):
    dh = rr.examples.panda()
    arm = _continuous_panda(tmp_path)
    lo, hi = arm.joint_limits
    free = np.array([True, False, False, False, False, False, True])
    np.testing.assert_array_equal(lo[free], -np.inf)
    np.testing.assert_array_equal(hi[free], np.inf)
    np.testing.assert_array_equal(lo[~free], dh.joint_limits[0][~free])  # the others kept as written
    np.testing.assert_array_equal(hi[~free], dh.joint_limits[1][~free])
    np.testing.assert_array_equal(arm.velocity_limits[1], dh.velocity_limits[1])  # all have a velocity
    th = np.random.default_rng(4).uniform(-2.0, 2.0, (5, 7))
    for t in th:
        np.testing.assert_allclose(arm.forward_kinematics(t), dh.forward_kinematics(t), rtol=0, atol=1e-14)
    pb = rr.examples.panda_problem(N=10, robot=arm)
    names = pb.state_constraint_names
    assert names[:7] == tuple(f"{k} upper" for k in arm.joint_names) and names[14:] == ("sphere@elbow",)
    assert arm.joint_names == tuple(f"joint{i}" for i in range(1, 8))  # the URDF's (panda_dh.urdf)
    # the rows of joints without a limit are the constant -1; the others are theta - upper, lower - theta
    for t in th:
        r = np.array(pb.model.state_constraints(t)).ravel()
        assert r.shape == (15,) and np.all(np.isfinite(r))
        np.testing.assert_array_equal(r[[0, 6, 7, 13]], -1.0)
        np.testing.assert_allclose(r[:7][~free], (t - hi)[~free], rtol=0, atol=1e-15)
        np.testing.assert_allclose(r[7:14][~free], (lo - t)[~free], rtol=0, atol=1e-15)
    # a joint far beyond where a limit would be is no violation
    far = np.array(pb.model.state_constraints(np.array([9.0, 0, 0, -1.5, 0, 1.5, -9.0]))).ravel()
    assert far[0] == far[6] == far[7] == far[13] == -1.0
    # describe() and the fingerprint take the infinities (json writes them as -Infinity / Infinity)
    d = json.loads(json.dumps(pb.describe()))
    assert d["joint_limits"][0][0] == -np.inf and d["joint_limits"][1][6] == np.inf
    assert d["joint_limits"][0][1] == -1.7628
    assert (
        pb.fingerprint() == rr.examples.panda_problem(N=10, robot=_continuous_panda(tmp_path)).fingerprint()
    )
    assert pb.fingerprint() != rr.examples.panda_problem(N=10).fingerprint()


@pytest.fixture(scope="module")
def continuous_panda(tmp_path_factory):
    return rr.examples.panda_problem(N=10, robot=_continuous_panda(tmp_path_factory.mktemp("urdf")))


def test_a_panda_with_continuous_joints_solves_saves_and_loads(continuous_panda, tmp_path):
    pb = continuous_panda
    sol = rr.solve_direct(pb)
    assert sol.converged
    assert sol.violations() == {"joint_limits": 0.0, "sphere@elbow": 0.0, "velocity_limits": 0.0}
    assert np.all(np.isfinite(sol.theta)) and np.isfinite(sol.cost)
    path = sol.save(tmp_path / "panda.npz")
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
    assert (
        meta["problem"]["joint_limits"][0][0] == -np.inf and meta["problem"]["joint_limits"][1][6] == np.inf
    )
    back = rr.Solution.load(path, pb)
    assert back.cost == sol.cost
    np.testing.assert_array_equal(back.theta, sol.theta)
    assert back.violations() == sol.violations()


@pytest.mark.slow
def test_a_panda_with_continuous_joints_solves_with_hard_constraints(continuous_panda):
    hard = rr.solve_direct(continuous_panda, constraints="hard")
    assert hard.converged
    assert hard.violations() == {"joint_limits": 0.0, "sphere@elbow": 0.0, "velocity_limits": 0.0}
    penalty = rr.solve_direct(continuous_panda)
    assert hard.cost == pytest.approx(penalty.cost, rel=1e-8)  # no limit is active: the same optimum


def test_a_shipped_arm_with_continuous_joints_keeps_them_unlimited():
    path = _robots_dir() / "kinova_description/robots/kinova.urdf"
    chain = rr.SerialChain.from_urdf(path, end_effector="j2s6s200_end_effector")
    kinds = [j.type for j in chain.urdf.movable]
    assert kinds == ["continuous", "revolute", "revolute", "continuous", "revolute", "continuous"]
    lo, hi = chain.joint_limits
    free = np.array([k == "continuous" for k in kinds])
    assert np.all(np.isneginf(lo[free])) and np.all(np.isposinf(hi[free]))
    np.testing.assert_array_equal(lo[~free], [j.lower for j in chain.urdf.movable if j.type == "revolute"])
    np.testing.assert_array_equal(hi[~free], [j.upper for j in chain.urdf.movable if j.type == "revolute"])
    assert np.all(np.isfinite(chain.velocity_limits[1]))  # each has a <limit velocity>


def test_a_given_joint_list_is_checked_against_the_chain():
    ok = ["shoulder_pan", "shoulder_lift", "forearm_slide", "wrist_roll"]
    valid = "shoulder_pan, shoulder_lift, forearm_slide, wrist_roll"
    assert rr.SerialChain.from_urdf(ROS_ARM, ok, "tool").n == 4  # positional, as before
    cases = {
        "no joint": ["shoulder_pan", "elbow", "forearm_slide", "wrist_roll"],
        "'shoulder_mount_joint' \\(fixed\\) are not movable": [
            "shoulder_pan",
            "shoulder_mount_joint",
            *ok[1:],
        ],
        "\\['cart_arm_joint'\\] are not on the chain from 'world' to 'tool'": [*ok, "cart_arm_joint"],
        "in chain order from 'world'": [ok[1], ok[0], *ok[2:]],
        "leaves out \\['forearm_slide'\\]": ["shoulder_pan", "shoulder_lift", "wrist_roll"],
        "listed twice": [*ok, "wrist_roll"],
    }
    for message, joints in cases.items():
        with pytest.raises(rr.InvalidProblemError, match=message) as e:
            rr.SerialChain.from_urdf(ROS_ARM, joints, "tool")
        assert valid in str(e.value)  # the message lists the valid names, in order


def test_mimic_floating_and_planar_joints_on_the_chain_are_refused():
    with pytest.raises(
        rr.InvalidProblemError, match=r"'finger_right_joint'.*mimics joint 'finger_left_joint'"
    ):
        rr.SerialChain.from_urdf(ROS_ARM, end_effector="finger_right")
    with pytest.raises(rr.InvalidProblemError, match=r"'camera_joint'.*is floating"):
        rr.SerialChain.from_urdf(ROS_ARM, end_effector="camera")
    with pytest.raises(rr.InvalidProblemError, match=r"'cart_joint'.*is planar"):
        rr.SerialChain.from_urdf(ROS_ARM, end_effector="cart_arm")
    # ... but below them is fine
    assert rr.SerialChain.from_urdf(ROS_ARM, end_effector="cart_arm", root="cart").n == 1
    # and the left finger (prismatic, not a mimic) extends the arm
    finger = rr.SerialChain.from_urdf(ROS_ARM, end_effector="finger_left")
    assert finger.n == 5 and finger.urdf.movable[-1].type == "prismatic"


def test_the_end_effector_must_be_a_link():
    with pytest.raises(rr.InvalidProblemError, match=r"needs end_effector=.*world, base_link"):
        rr.SerialChain.from_urdf(ROS_ARM)
    with pytest.raises(rr.UnknownPointError, match="no point 'hand'; choose one of: world, base_link"):
        rr.SerialChain.from_urdf(ROS_ARM, end_effector="hand")


def _xml(joints: str, links=("a", "b", "c")) -> str:
    return "<robot name='x'>" + "".join(f"<link name='{k}'/>" for k in links) + joints + "</robot>"


def test_malformed_urdfs_are_refused_with_what_is_wrong():
    rev = "<joint name='{n}' type='revolute'><parent link='{p}'/><child link='{c}'/>{extra}</joint>"
    j = lambda n, p, c, extra="": rev.format(n=n, p=p, c=c, extra=extra)
    with pytest.raises(rr.InvalidProblemError, match="'j1' has a zero axis"):
        rr.SerialChain.from_urdf(_xml(j("j1", "a", "b", "<axis xyz='0 0 0'/>"), ("a", "b")), end_effector="b")
    with pytest.raises(rr.InvalidProblemError, match=r"several root links \(a, c\); give root="):
        rr.SerialChain.from_urdf(_xml(j("j1", "a", "b")), end_effector="b")
    assert rr.SerialChain.from_urdf(_xml(j("j1", "a", "b")), end_effector="b", root="a").n == 1
    bad = {
        "not valid XML": "<robot><link name='a'></robot>",
        "root element is <sdf>": "<sdf/>",
        "refers to link 'z', which has no <link>": _xml(j("j1", "a", "z")),
        "'j1' has type 'hinge'": _xml(
            "<joint name='j1' type='hinge'><parent link='a'/><child link='b'/></joint>"
        ),
        "origin xyz must be 3 finite number": _xml(j("j1", "a", "b", "<origin xyz='0 1'/>")),
        "limit lower must be 1 number": _xml(j("j1", "a", "b", "<limit lower='x'/>")),
        "lower limit 1.0 > upper limit -1.0": _xml(j("j1", "a", "b", "<limit lower='1' upper='-1'/>")),
        "'b' is the child of two joints": _xml(j("j1", "a", "b") + j("j2", "c", "b")),
        "joint 'j1' is defined twice": _xml(j("j1", "a", "b") + j("j1", "b", "c")),
        r"joints 'j1' \(a -> b\), 'j2' \(b -> a\) form a loop": _xml(
            j("j1", "a", "b") + j("j2", "b", "a"), links=("a", "b")
        ),
        "a xacro file": "<robot xmlns:xacro='http://www.ros.org/wiki/xacro'><xacro:include filename='x'/>"
        + "</robot>",
    }
    for message, text in bad.items():
        with pytest.raises(rr.FileFormatError, match=message):
            urdf.load(text)
    with pytest.raises(rr.InvalidProblemError, match="has no <link>"):
        rr.SerialChain.from_urdf("<robot name='empty'/>", end_effector="tool0")
    with pytest.raises(rr.FileAccessError, match="must start with '<'"):
        urdf.load(DATA / "no_such.urdf")


_REV = "<joint name='{n}' type='revolute'><parent link='{p}'/><child link='{c}'/><axis xyz='0 0 1'/></joint>"


def _joints(*triples) -> str:
    return "".join(_REV.format(n=n, p=p, c=c) for n, p, c in triples)


@pytest.mark.parametrize(
    ("links", "joints", "message"),
    [
        # a loop beside the root: 'base' is a root, a and b are each other's parent
        (
            ("base", "a", "b"),
            [("a_to_b", "a", "b"), ("b_to_a", "b", "a")],
            "'a_to_b' (a -> b), 'b_to_a' (b -> a)",
        ),
        # a loop of three hanging below a chain from the root
        (
            ("base", "a", "b", "c"),
            [("j0", "base", "a"), ("j1", "b", "c"), ("j2", "c", "b")],
            "'j1' (b -> c), 'j2' (c -> b)",
        ),
        (
            ("a", "b", "c"),
            [("ab", "a", "b"), ("bc", "b", "c"), ("ca", "c", "a")],
            "'ab' (a -> b), 'bc' (b -> c), 'ca' (c -> a)",
        ),
        (("a",), [("self", "a", "a")], "'self' (a -> a)"),
    ],
)
def test_a_joint_loop_is_refused_naming_its_joints(links, joints, message):
    text = _xml(_joints(*joints), links)
    t = time.perf_counter()
    with pytest.raises(rr.FileFormatError, match=re.escape(message) + " form a loop"):
        urdf.load(text)
    with pytest.raises(rr.FileFormatError, match="form a loop"):
        rr.SerialChain.from_urdf(text, end_effector=links[-1])
    assert time.perf_counter() - t < 1.0  # it used to never return


def test_a_link_with_two_parents_is_refused_naming_both_joints():
    text = _xml(_joints(("j1", "a", "c"), ("j2", "b", "c")), ("a", "b", "c"))
    with pytest.raises(rr.FileFormatError, match=r"link 'c' is the child of two joints \('j1', 'j2'\)"):
        urdf.load(text)


def test_a_hand_built_tree_with_a_loop_is_refused_by_path():
    j = urdf.load(_xml(_joints(("ab", "a", "b"), ("bc", "b", "c")))).joints
    closing = urdf.Joint("ca", "fixed", "c", "a", np.eye(4), np.ones(3))
    looped = urdf.URDF("x", ("a", "b", "c"), {**j, "ca": closing}, ())
    with pytest.raises(rr.InvalidProblemError, match="the joints above link 'c' form a loop"):
        looped.path("c")


def test_the_rpy_convention_is_urdfs():
    r, p, y = 0.3, -0.5, 1.2
    np.testing.assert_allclose(urdf.rpy_matrix((r, p, y)), _rpy(r, p, y), atol=1e-15)
    # a pure roll turns y into z
    np.testing.assert_allclose(urdf.rpy_matrix((HALF_PI, 0, 0)) @ [0, 1, 0], [0, 0, 1], atol=1e-15)


# -- real arms, as shipped, against pinocchio -------------------------------------------------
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


#: (file under example-robot-data/robots, end-effector link, root link, from_urdf keyword arguments)
ARMS = [
    ("ur_description/urdf/ur5_robot.urdf", "ee_link", None, {}),
    ("ur_description/urdf/ur5_robot.urdf", "tool0", None, {}),
    ("panda_description/urdf/panda.urdf", "panda_link8", None, {}),
    ("panda_description/urdf/panda.urdf", "panda_hand_tcp", None, {}),
    ("ur_description/urdf/ur3_robot.urdf", "tool0", None, {}),
    ("ur_description/urdf/ur10_robot.urdf", "tool0", None, {}),
    ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", None, {}),  # 3 continuous
    ("xarm_description/urdf/xarm7.urdf", "link_eef", None, {}),
    ("z1_description/urdf/z1.urdf", "gripperMover", None, {}),
    ("so_arm_description/urdf/so101.urdf", "gripper_frame_link", None, {}),
    ("talos_data/robots/talos_left_arm.urdf", "gripper_left_motor_double_link", None, {}),
    ("baxter_description/urdf/baxter.urdf", "left_gripper", "torso", {}),
    ("tiago_description/robots/tiago_no_hand.urdf", "wrist_ft_tool_link", "torso_fixed_link", {}),
]


def _pinocchio_q(pin, model, names, theta):
    q = pin.neutral(model)
    for name, x in zip(names, theta, strict=True):
        jm = model.joints[model.getJointId(name)]
        if jm.nq == 2:  # continuous: (cos, sin)
            q[jm.idx_q : jm.idx_q + 2] = np.cos(x), np.sin(x)
        else:
            q[jm.idx_q] = x
    return q


@pytest.mark.parametrize(
    ("file", "ee", "root", "kwargs"), ARMS, ids=[f"{a[0].split('/')[-1]}:{a[1]}" for a in ARMS]
)
def test_real_arms_as_shipped_agree_with_pinocchio(file, ee, root, kwargs):
    path = _robots_dir() / file
    import pinocchio as pin

    chain = rr.SerialChain.from_urdf(path, end_effector=ee, root=root, **kwargs)
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    names = [j.name for j in chain.urdf.movable]
    frame, base = model.getFrameId(ee), model.getFrameId(chain.urdf.root)
    cols = [model.joints[model.getJointId(k)].idx_v for k in names]
    Jw = _angular_jacobian(chain)
    lo, hi = chain.joint_limits or (np.full(chain.n, -np.inf), np.full(chain.n, np.inf))
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)  # continuous: ±π
    rng = np.random.default_rng(7)
    for _ in range(10):
        th = rng.uniform(lo, hi)
        q = _pinocchio_q(pin, model, names, th)
        pin.framesForwardKinematics(model, data, q)
        oMb = data.oMf[base]
        bMe = oMb.actInv(data.oMf[frame])
        np.testing.assert_allclose(chain.forward_kinematics(th), bMe.translation, rtol=0, atol=1e-9)
        np.testing.assert_allclose(chain.rotation(th), bMe.rotation, rtol=0, atol=1e-9)
        for i, k in enumerate(names):
            p = oMb.actInv(data.oMi[model.getJointId(k)]).translation
            np.testing.assert_allclose(chain.point(f"joint{i + 1}", th), p, rtol=0, atol=1e-9)
        J = pin.computeFrameJacobian(model, data, q, frame, pin.LOCAL_WORLD_ALIGNED)[:, cols]
        R = oMb.rotation.T  # world-aligned -> base-aligned
        np.testing.assert_allclose(chain.jacobian(th), R @ J[:3], rtol=0, atol=1e-9)
        np.testing.assert_allclose(Jw(th), R @ J[3:], rtol=0, atol=1e-9)


def test_ur5_and_panda_load_quietly_and_quickly(capfd):
    robots = _robots_dir()
    for file, ee, n in (
        ("ur_description/urdf/ur5_robot.urdf", "ee_link", 6),
        ("panda_description/urdf/panda.urdf", "panda_link8", 7),
    ):
        start = time.perf_counter()
        chain = rr.SerialChain.from_urdf(robots / file, end_effector=ee)
        assert time.perf_counter() - start < 2.0
        assert chain.n == n and chain.joint_limits is not None and chain.velocity_limits is not None
    out, err = capfd.readouterr()
    assert out == "" and err == ""
