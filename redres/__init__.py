"""redres: global resolution of kinematic redundancy as an optimal-control problem.

The package is layered, each layer importing only the ones below it:

- :mod:`redres.model`: robots, tasks, the work cell, the validated Problem, its symbolic Model;
- :mod:`redres.results`: the Solution every solver returns, its verdict and trajectories;
- :mod:`redres.solvers`: the stage-1 solvers behind one interface, registered by name;
- :mod:`redres.drivers`: feasibility by continuation, the stage-2 search, convergence studies;
- :mod:`redres.reports`: comparisons, plots (``redres.plot``), the check of a motion against the
  URDF's own collision meshes (``check_meshes``), ``redres paper``, ``redres bench``.
"""

import warnings
from typing import TYPE_CHECKING

from ._lazy import lazy_attributes
from .exceptions import (
    ConvergenceError,
    FileAccessError,
    FileFormatError,
    GridWarning,
    ImmutableError,
    InvalidOptionError,
    InvalidProblemError,
    JointLimitWarning,
    MissingDependencyError,
    PathSpanWarning,
    PoseError,
    RedresError,
    SearchError,
    SingularityError,
    SingularityWarning,
    SparseSearchWarning,
    StaticContactWarning,
    UnknownPointError,
)

if TYPE_CHECKING:
    from . import examples
    from .drivers.convergence import ConvergenceStudy, convergence_study
    from .drivers.feasible import solve_feasible
    from .drivers.stage2 import (
        Evaluation,
        Execution,
        SearchOptions,
        SearchResult,
        SelfMotionManifold,
        search_initial_pose,
    )
    from .model.ik import IKCandidate, IKResult, inverse_kinematics, start_pose
    from .model.problem import Numerics, Penalties, Problem, inverse_manipulability
    from .model.robots import PlanarArm, Robot, SerialChain
    from .model.symbolic import Cost, Costates, Gradient, Model, Rollout, Samples
    from .model.tasks import AxisTask, Circle, PathTask, PoseTask, Task, TaskKinematics, task_kinematics
    from .model.world import (
        BallObstacle,
        BoxObstacle,
        Capsule,
        CapsuleObstacle,
        CircleObstacle,
        CylinderObstacle,
        HalfSpaceObstacle,
        Obstacle,
        SegmentObstacle,
        SelfCollision,
        SphereObstacle,
    )
    from .reports.compare import Comparison, compare
    from .reports.meshes import MeshReport, check_meshes
    from .results import STATUSES, SampledTrajectory, Solution, Tolerances, TrajectoryCheck, Verdict
    from .solvers import (
        DirectNLP,
        SolverSpec,
        build_direct,
        compile_kernels,
        get_solver,
        initial_pose_gradient,
        register_solver,
        solve_direct,
        solve_indirect,
    )

__version__ = "0.4.0"

__all__ = [
    "STATUSES",
    "AxisTask",
    "BallObstacle",
    "BoxObstacle",
    "Capsule",
    "CapsuleObstacle",
    "Circle",
    "CircleObstacle",
    "Comparison",
    "ConvergenceError",
    "ConvergenceStudy",
    "Cost",
    "Costates",
    "CylinderObstacle",
    "DirectNLP",
    "Evaluation",
    "Execution",
    "FileAccessError",
    "FileFormatError",
    "Gradient",
    "GridWarning",
    "HalfSpaceObstacle",
    "IKCandidate",
    "IKResult",
    "ImmutableError",
    "InvalidOptionError",
    "InvalidProblemError",
    "JointLimitWarning",
    "MeshReport",
    "MissingDependencyError",
    "Model",
    "Numerics",
    "Obstacle",
    "PathSpanWarning",
    "PathTask",
    "Penalties",
    "PlanarArm",
    "PoseError",
    "PoseTask",
    "Problem",
    "RedresError",
    "Robot",
    "Rollout",
    "SampledTrajectory",
    "Samples",
    "SearchError",
    "SearchOptions",
    "SearchResult",
    "SegmentObstacle",
    "SelfCollision",
    "SelfMotionManifold",
    "SerialChain",
    "SingularityError",
    "SingularityWarning",
    "Solution",
    "SolverSpec",
    "SparseSearchWarning",
    "SphereObstacle",
    "StaticContactWarning",
    "Task",
    "TaskKinematics",
    "Tolerances",
    "TrajectoryCheck",
    "UnknownPointError",
    "Verdict",
    "__version__",
    "build_direct",
    "check_meshes",
    "compare",
    "compile_kernels",
    "convergence_study",
    "examples",
    "get_solver",
    "initial_pose_gradient",
    "inverse_kinematics",
    "inverse_manipulability",
    "register_solver",
    "search_initial_pose",
    "solve_direct",
    "solve_feasible",
    "solve_indirect",
    "start_pose",
    "task_kinematics",
]


#: Each public name (the exceptions aside) -> the module it is imported from on first use.
_LAZY: dict[str, str] = {
    **dict.fromkeys(["convergence_study", "ConvergenceStudy"], ".drivers.convergence"),
    **dict.fromkeys(["solve_feasible"], ".drivers.feasible"),
    **dict.fromkeys(
        [
            "Evaluation",
            "Execution",
            "search_initial_pose",
            "SearchOptions",
            "SearchResult",
            "SelfMotionManifold",
        ],
        ".drivers.stage2",
    ),
    **dict.fromkeys(["IKCandidate", "IKResult", "inverse_kinematics", "start_pose"], ".model.ik"),
    **dict.fromkeys(["inverse_manipulability", "Numerics", "Penalties", "Problem"], ".model.problem"),
    **dict.fromkeys(["PlanarArm", "Robot", "SerialChain"], ".model.robots"),
    **dict.fromkeys(["Cost", "Costates", "Gradient", "Model", "Rollout", "Samples"], ".model.symbolic"),
    **dict.fromkeys(
        ["AxisTask", "Circle", "PathTask", "PoseTask", "Task", "task_kinematics", "TaskKinematics"],
        ".model.tasks",
    ),
    **dict.fromkeys(
        [
            "BallObstacle",
            "BoxObstacle",
            "Capsule",
            "CapsuleObstacle",
            "CircleObstacle",
            "CylinderObstacle",
            "HalfSpaceObstacle",
            "Obstacle",
            "SegmentObstacle",
            "SelfCollision",
            "SphereObstacle",
        ],
        ".model.world",
    ),
    **dict.fromkeys(["compare", "Comparison"], ".reports.compare"),
    **dict.fromkeys(["check_meshes", "MeshReport"], ".reports.meshes"),
    **dict.fromkeys(
        ["SampledTrajectory", "Solution", "STATUSES", "Tolerances", "TrajectoryCheck", "Verdict"], ".results"
    ),
    **dict.fromkeys(
        [
            "build_direct",
            "compile_kernels",
            "DirectNLP",
            "get_solver",
            "initial_pose_gradient",
            "register_solver",
            "solve_direct",
            "solve_indirect",
            "SolverSpec",
        ],
        ".solvers",
    ),
}
#: The subpackages and modules, imported on first use as ``redres.<name>``.
_SUBMODULES = ("drivers", "examples", "exceptions", "model", "plot", "reports", "results", "solvers")


def _deprecated(name: str):
    """``redres.Trajectory``, the name of :class:`Rollout` in redres < 0.5, with a DeprecationWarning."""
    if name == "Trajectory":
        warnings.warn(
            "redres.Trajectory is now redres.Rollout (the model's motion on the grid)", DeprecationWarning, 3
        )
        return __getattr__("Rollout")
    raise AttributeError(f"module 'redres' has no attribute {name!r}")


__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES, _deprecated)
