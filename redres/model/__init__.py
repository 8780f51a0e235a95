"""The model layer: robots, tasks, obstacles, the validated Problem and its symbolic Model.

Nothing here solves anything. Modules, one concept each: :mod:`~redres.model.kinematics` (task
error and Jacobian Functions, the null-space basis, the projection onto Γ, content hashes),
:mod:`~redres.model.robot` (the Robot base), :mod:`~redres.model.robots` (PlanarArm),
:mod:`~redres.model.serial_chain` (SerialChain from DH or a URDF, with
:mod:`~redres.model.urdf_chain`), :mod:`~redres.model.urdf` (the URDF reader, its elements in
:mod:`~redres.model.urdf_elements`),
:mod:`~redres.model.collision` (link capsules from a URDF's collision geometry),
:mod:`~redres.model.volumes` (link capsules and the obstacles against them),
:mod:`~redres.model.tasks` and :mod:`~redres.model.paths` (what the end effector follows),
:mod:`~redres.model.obstacles` (constraints that measure themselves),
:mod:`~redres.model.geometry` (exact signed distances), :mod:`~redres.model.problem` (the
immutable Problem, its checks in :mod:`~redres.model.problem_checks`), :mod:`~redres.model.model`
(the CasADi Functions, built once per problem: its terms in :mod:`~redres.model.model_terms`,
its result types in :mod:`~redres.model.model_results`, memo and export in
:mod:`~redres.model.model_store`), :mod:`~redres.model.hold` (the controls between nodes),
:mod:`~redres.model.sampling` (the one sampler between the nodes, the verdict's measures) and
:mod:`~redres.model.ik` (inverse kinematics and start poses; its steps and checks in
:mod:`~redres.model.ik_steps` and :mod:`~redres.model.ik_checks`).
"""

from .ik import IKCandidate, IKResult, inverse_kinematics, start_pose
from .problem import Problem, inverse_manipulability
from .robots import PlanarArm, Robot, SerialChain
from .settings import Numerics, Penalties
from .symbolic import (
    FUNCTION_OPTIONS,
    SAMPLES_PER_INTERVAL,
    Cost,
    Costates,
    Gradient,
    Model,
    Samples,
    Trajectory,
)
from .tasks import AxisTask, Circle, PathTask, PoseTask, Task, TaskKinematics, task_kinematics
from .world import (
    BallObstacle,
    BoxObstacle,
    Capsule,
    CapsuleObstacle,
    CircleObstacle,
    HalfSpaceObstacle,
    Obstacle,
    SegmentObstacle,
    SelfCollision,
    SphereObstacle,
)

__all__ = [
    "FUNCTION_OPTIONS",
    "SAMPLES_PER_INTERVAL",
    "AxisTask",
    "BallObstacle",
    "BoxObstacle",
    "Capsule",
    "CapsuleObstacle",
    "Circle",
    "CircleObstacle",
    "Cost",
    "Costates",
    "Gradient",
    "HalfSpaceObstacle",
    "IKCandidate",
    "IKResult",
    "Model",
    "Numerics",
    "Obstacle",
    "PathTask",
    "Penalties",
    "PlanarArm",
    "PoseTask",
    "Problem",
    "Robot",
    "Samples",
    "SegmentObstacle",
    "SelfCollision",
    "SerialChain",
    "SphereObstacle",
    "Task",
    "TaskKinematics",
    "Trajectory",
    "inverse_kinematics",
    "inverse_manipulability",
    "start_pose",
    "task_kinematics",
]
