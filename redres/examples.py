"""Ready-made problems: the paper's example (Section 5) and friends."""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import InvalidOptionError, InvalidProblemError, MissingDependencyError
from .model.problem import Problem
from .model.robots import PlanarArm, SerialChain
from .model.tasks import Circle, PoseTask
from .model.world import BallObstacle

__all__ = [
    "PAPER_FORMULATION",
    "PAPER_THETA0",
    "ROBOTS",
    "SRDFS",
    "panda",
    "panda_pose_problem",
    "panda_problem",
    "paper_problem",
    "planar_problem",
    "robot",
    "robot_package_dirs",
    "robot_srdf",
    "robot_urdf",
]

#: The arms :func:`robot` and :func:`robot_urdf` know: name -> (URDF file, its end-effector link).
#: ``ur5`` ships with redres (``redres/data/ur5.urdf``, kinematics and limits; its meshes come
#: with example-robot-data); the others are the URDFs of the ``example-robot-data`` package
#: (installed by the ``robots`` extra), as shipped, under its ``robots/`` folder.
ROBOTS: dict[str, tuple[str, str]] = {
    "ur5": ("redres:ur5.urdf", "tool0"),
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp"),
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "tool0"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0"),
    "xarm7": ("xarm_description/urdf/xarm7.urdf", "link_eef"),
    "kinova": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector"),
}
#: The SRDFs example-robot-data ships with the :data:`ROBOTS` (under its ``robots/`` folder): the
#: link pairs they disable are left out of the self-collision pairs (``from_urdf(srdf=...)``).
SRDFS: dict[str, str] = {
    "ur5": "ur_description/srdf/ur5.srdf",
    "panda": "panda_description/srdf/panda.srdf",
    "xarm7": "xarm_description/srdf/xarm7.srdf",
    "kinova": "kinova_description/srdf/kinova.srdf",
}

#: The paper's initial pose θ(0) [rad] (Section 5, rounded to 3 decimals there).
PAPER_THETA0 = (-1.521, 1.951, 1.353)


#: The formulation of every preset here: the paper's periodic boundary (positions only, eq. 25)
#: and its obstacle distance measure R² − d² (eq. 38), so that their costs are the paper's.
PAPER_FORMULATION = {"boundary": "periodic-positions", "obstacle_penalty": "paper"}


def _problem(constraints: bool, changes: dict, **fields) -> Problem:
    """A Problem in the paper's formulation (:data:`PAPER_FORMULATION`) with the project's penalty
    weights on (100) or off (0), then the user's changes (an unknown field is refused before
    anything is built)."""
    known = {f.name for f in dataclasses.fields(Problem) if f.init} | {"penalties"}  # deprecated, still taken
    if set(changes) - known:
        raise InvalidProblemError(
            f"Problem has no field(s) {sorted(set(changes) - known)}; its fields: {', '.join(sorted(known))}"
        )
    weight = 100.0 if constraints else 0.0
    weights = {"state_penalty_weights": weight, "velocity_penalty_weights": weight}
    arguments: dict[str, Any] = PAPER_FORMULATION | fields | weights | changes
    return Problem(**arguments)


def paper_problem(constraints: bool = True, **changes) -> Problem:
    r"""The seed paper's 3-dof example (Section 5, Table 2, eqs. 36–38).

    - ``PlanarArm([3.0, 2.5, 2.0])``, task x(t) = (3 − cos 2πt, −sin 2πt), t ∈ [0, 1], N = 100;
    - θ(0) = [−1.521, 1.951, 1.353] (projected onto Γ(x(0))), W = I, k_h = 1,
      p = 1/√det(JJᵀ);
    - joint limits ±[1.7, 2.1, 2.1] rad, joint-rate limits ±2 rad/s (Table 2);
    - the obstacle r₇ of eq. 38: a disc of radius √2 at (4.3, −3.0) against the end of link 2.

    The paper's formulation (:data:`PAPER_FORMULATION`): its periodic boundary on the positions
    (``boundary="periodic-positions"``) and its distance measure R² − d² for r₇
    (``obstacle_penalty="paper"``). The penalty weights are **not** in the paper; they are this
    project's choice:
    φᵢ = 100 (all seven state constraints), K_t = 100·I₆, K_f = 1000·I₃, k_f = 1000.
    With ``constraints=False`` the velocity-limit and state penalties are off (φ = 0, K_t = 0);
    the limits are kept so that violations can still be reported.

    Args:
        constraints: Whether the inequality constraints are penalized (Fig. 2) or not (Fig. 1).
        **changes: Fields of :class:`~redres.Problem` to override (e.g. ``N=200``).
    """
    arm = PlanarArm([3.0, 2.5, 2.0])
    task = Circle(center=(3.0, 0.0), radius=1.0, period=1.0, start_angle=np.pi)
    return _problem(
        constraints,
        changes,
        robot=arm,
        task=task,
        theta0=PAPER_THETA0,
        t0=0.0,
        tf=1.0,
        N=100,
        velocity_weight=np.eye(3),
        pose_weight=1.0,
        joint_limits=(-np.array([1.7, 2.1, 2.1]), np.array([1.7, 2.1, 2.1])),
        velocity_limits=(-2.0 * np.ones(3), 2.0 * np.ones(3)),
        obstacles=(BallObstacle(center=(4.3, -3.0), radius=np.sqrt(2.0), name="r7", point="link2_end"),),
        periodic_weights=1000.0,
        state_terminal_weight=1000.0,
    )


def planar_problem(n: int, constraints: bool = False, **changes) -> Problem:
    """An n-link planar arm (total reach 7.5, like the paper's) tracking a circle of radius 1.

    The start pose is a curl θᵢ = 3.5/n (the arm bent into an arc, its end effector about 4.2
    from the base); the circle starts there, lies between it and the base, and is traced once
    per second counter-clockwise. With
    ``constraints`` the joints are limited to ±2.5 rad and ±3 rad/s with the paper's weights.
    Used for the scaling benchmarks and tests with many degrees of redundancy. The paper's
    formulation (:data:`PAPER_FORMULATION`).

    Args:
        n: Number of links, >= 3.
        constraints: Whether joint and rate limits are penalized.
        **changes: Fields of :class:`~redres.Problem` to override.
    """
    arm = PlanarArm(np.full(n, 7.5 / n))
    theta0 = np.full(n, 3.5 / n)
    x0 = arm.forward_kinematics(theta0)
    inward = -x0 / np.linalg.norm(x0)
    task = Circle(
        center=x0 + inward, radius=1.0, period=1.0, start_angle=float(np.arctan2(-inward[1], -inward[0]))
    )
    return _problem(
        constraints,
        changes,
        robot=arm,
        task=task,
        theta0=theta0,
        N=100,
        joint_limits=(-2.5 * np.ones(n), 2.5 * np.ones(n)),
        velocity_limits=(-3.0 * np.ones(n), 3.0 * np.ones(n)),
    )


#: The Franka Emika Panda's ready pose [rad].
PANDA_READY = (0.0, -np.pi / 4, 0.0, -3 * np.pi / 4, 0.0, np.pi / 2, np.pi / 4)


def panda() -> SerialChain:
    """The Franka Emika Panda: modified (Craig) DH parameters, joint and rate limits from its datasheet."""
    pi = np.pi
    return SerialChain.from_dh(
        a=[0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088],
        d=[0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0],
        alpha=[0.0, -pi / 2, pi / 2, pi / 2, -pi / 2, pi / 2, pi / 2],
        convention="modified",
        tool_d=0.107,
        joint_limits=(
            [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973],
            [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
        ),
        velocity_limits=(
            -np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]),
            np.array([2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]),
        ),
        name="Franka Panda",
    )


def panda_problem(constraints: bool = True, **changes) -> Problem:
    """The Panda tracks a horizontal circle (radius 0.15 m, 2 s) in front of it, m = 3, α ∈ ℝ⁴.

    The circle starts at the flange position of the ready pose (0.307, 0, 0.590) m, its center
    0.15 m closer to the base; a sphere of radius 0.1 m sits 0.2 m above the circle's center
    against the elbow (joint 4's origin). Weights and formulation (:data:`PAPER_FORMULATION`:
    the cycle closes in positions only, the sphere penalized by R² − d²) as in
    :func:`paper_problem`, N = 50.
    """
    arm = panda()
    theta0 = np.array(PANDA_READY)
    x0 = arm.forward_kinematics(theta0)
    task = Circle(center=x0 - np.array([0.15, 0.0, 0.0]), radius=0.15, period=2.0, start_angle=0.0)
    return _problem(
        constraints,
        changes,
        robot=arm,
        task=task,
        theta0=theta0,
        t0=0.0,
        tf=2.0,
        N=50,
        obstacles=(
            BallObstacle(
                center=x0 + np.array([-0.15, 0.0, 0.2]), radius=0.1, name="sphere@elbow", point="joint4"
            ),
        ),
    )


def panda_pose_problem(constraints: bool = True, **changes) -> Problem:
    """:func:`panda_problem` with the flange's orientation held too (m = 6, one degree of redundancy).

    The flange keeps the ready pose's downward orientation while it tracks the circle, so the
    task is a position-and-orientation task with the geometric Jacobian and Γ(x(t₀)) is a curve.
    """
    base = panda_problem(constraints)
    task = PoseTask(base.task, base.robot.rotation(base.theta0), name="circle, flange down")
    return base.replace(task=task, **changes)


def robot_package_dirs() -> list[Path]:
    """The folders that hold example-robot-data's ROS packages (for ``package://`` mesh paths), or
    ``[]`` when that package is not installed."""
    metadata = importlib.import_module("importlib.metadata")  # ~0.1 s of imports, only here
    try:
        files = metadata.files("example-robot-data") or []
    except metadata.PackageNotFoundError:
        return []
    for f in files:
        parts = Path(str(f)).parts
        if "example-robot-data" in parts and parts[-1].endswith(".urdf"):
            located = Path(str(f.locate()))
            depth = len(parts) - parts.index("example-robot-data")
            return [located.parents[depth - 1]]
    return []


def robot_urdf(name: str) -> Path:
    """The URDF file of one of the :data:`ROBOTS` (e.g. ``"ur5"``, bundled; ``"panda"``, ``"xarm7"``).

    Raises:
        InvalidOptionError: An unknown name (the message lists the known ones).
        MissingDependencyError: The robot's URDF is example-robot-data's and that package is not
            installed (``pip install 'redres[robots]'``).
    """
    if name not in ROBOTS:
        raise InvalidOptionError(f"unknown robot {name!r}; choose one of: {', '.join(ROBOTS)}")
    where = ROBOTS[name][0]
    if where.startswith("redres:"):
        return Path(__file__).parent / "data" / where.removeprefix("redres:")
    dirs = robot_package_dirs()
    if not dirs:
        raise MissingDependencyError(f"the {name} URDF", "example-robot-data", "robots")
    return dirs[0] / "example-robot-data" / "robots" / where


def robot_srdf(name: str) -> Path | None:
    """The SRDF of one of the :data:`ROBOTS` (:data:`SRDFS`), or None when it has none or
    example-robot-data is not installed."""
    if name not in ROBOTS:
        raise InvalidOptionError(f"unknown robot {name!r}; choose one of: {', '.join(ROBOTS)}")
    dirs = robot_package_dirs()
    if name not in SRDFS or not dirs:
        return None
    path = dirs[0] / "example-robot-data" / "robots" / SRDFS[name]
    return path if path.is_file() else None


def robot(name: str, **options) -> SerialChain:
    """One of the :data:`ROBOTS` read from its URDF: :meth:`SerialChain.from_urdf
    <redres.SerialChain.from_urdf>` with the robot's end-effector link, example-robot-data's
    package folders for its meshes (``collision="mesh"``) and its SRDF (:func:`robot_srdf`: the
    link pairs it disables are no self-collision pairs), over which ``options`` go.

    Example: ``rr.examples.robot("panda", collision="mesh")`` (link capsules fitted to its
    collision meshes, with the ``collision`` extra).
    """
    path = robot_urdf(name)
    options = {
        "end_effector": ROBOTS[name][1],
        "package_dirs": robot_package_dirs(),
        "srdf": robot_srdf(name),
    } | options
    return SerialChain.from_urdf(path, **options)
