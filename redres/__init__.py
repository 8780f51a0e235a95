"""redres: global resolution of kinematic redundancy as an optimal-control problem."""

from . import examples
from .compare import Comparison, compare
from .convergence import ConvergenceStudy, convergence_study
from .direct import DirectNLP, build_direct, solve_direct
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
from .ik import IKCandidate, IKResult, inverse_kinematics, start_pose
from .indirect import initial_pose_gradient, solve_indirect
from .kernel_cache import compile_kernels
from .kinematics import TaskKinematics, task_kinematics
from .manifold import SelfMotionManifold
from .model import Cost, Costates, Gradient, Model, Trajectory
from .obstacles import CircleObstacle, Obstacle, SegmentObstacle, SphereObstacle
from .paths import PathTask
from .problem import Problem, inverse_manipulability
from .robots import PlanarArm, Robot, SerialChain
from .search import Evaluation, SearchResult, search_initial_pose
from .solution import STATUSES, Solution
from .tasks import Circle, PoseTask, Task
from .trajectory import SampledTrajectory, TrajectoryCheck
from .verdict import Tolerances, Verdict, solve_feasible

__version__ = "0.3.0"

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
    "FileFormatError",
    "Gradient",
    "IKCandidate",
    "IKResult",
    "InvalidOptionError",
    "InvalidProblemError",
    "JointLimitWarning",
    "MissingDependencyError",
    "Model",
    "Obstacle",
    "PathTask",
    "PlanarArm",
    "PoseError",
    "PoseTask",
    "Problem",
    "RedresError",
    "Robot",
    "SampledTrajectory",
    "SearchError",
    "SearchResult",
    "SegmentObstacle",
    "SelfMotionManifold",
    "SerialChain",
    "SingularityError",
    "SingularityWarning",
    "Solution",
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
    "initial_pose_gradient",
    "inverse_kinematics",
    "inverse_manipulability",
    "search_initial_pose",
    "solve_direct",
    "solve_feasible",
    "solve_indirect",
    "start_pose",
    "task_kinematics",
]
