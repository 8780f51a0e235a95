"""redres: global resolution of kinematic redundancy as an optimal-control problem.

The package is layered, each layer importing only the ones below it:

- :mod:`redres.model`: robots, tasks, obstacles, the validated Problem, its symbolic Model;
- :mod:`redres.results`: the Solution every solver returns, its verdict and trajectories;
- :mod:`redres.solvers`: the stage-1 solvers behind one interface, registered by name;
- :mod:`redres.drivers`: feasibility by continuation, the stage-2 search, convergence studies;
- :mod:`redres.reports`: comparisons, plots (``redres.plot``), ``redres paper``, ``redres bench``.
"""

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
from .exceptions import (
    FileFormatError,
    InvalidOptionError,
    InvalidProblemError,
    JointLimitWarning,
    MissingDependencyError,
    PoseError,
    RedresError,
    SearchError,
    SingularityError,
    SingularityWarning,
    UnknownPointError,
)
from .model import (
    Circle,
    CircleObstacle,
    Cost,
    Costates,
    Gradient,
    IKCandidate,
    IKResult,
    Model,
    Numerics,
    Obstacle,
    PathTask,
    Penalties,
    PlanarArm,
    PoseTask,
    Problem,
    Robot,
    Samples,
    SegmentObstacle,
    SerialChain,
    SphereObstacle,
    Task,
    TaskKinematics,
    Trajectory,
    inverse_kinematics,
    inverse_manipulability,
    start_pose,
    task_kinematics,
)
from .reports.compare import Comparison, compare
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
    "Circle",
    "CircleObstacle",
    "Comparison",
    "ConvergenceStudy",
    "Cost",
    "Costates",
    "DirectNLP",
    "Evaluation",
    "Execution",
    "FileFormatError",
    "Gradient",
    "IKCandidate",
    "IKResult",
    "InvalidOptionError",
    "InvalidProblemError",
    "JointLimitWarning",
    "MissingDependencyError",
    "Model",
    "Numerics",
    "Obstacle",
    "PathTask",
    "Penalties",
    "PlanarArm",
    "PoseError",
    "PoseTask",
    "Problem",
    "RedresError",
    "Robot",
    "SampledTrajectory",
    "Samples",
    "SearchError",
    "SearchOptions",
    "SearchResult",
    "SegmentObstacle",
    "SelfMotionManifold",
    "SerialChain",
    "SingularityError",
    "SingularityWarning",
    "Solution",
    "SolverSpec",
    "SphereObstacle",
    "Task",
    "TaskKinematics",
    "Tolerances",
    "Trajectory",
    "TrajectoryCheck",
    "UnknownPointError",
    "Verdict",
    "__version__",
    "build_direct",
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
