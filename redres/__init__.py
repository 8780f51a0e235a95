"""redres: global resolution of kinematic redundancy as an optimal-control problem."""

from . import examples
from .compare import Comparison, compare
from .direct import DirectNLP, build_direct, solve_direct
from .exceptions import (
    FileFormatError,
    InvalidOptionError,
    InvalidProblemError,
    MissingDependencyError,
    PoseError,
    RedresError,
    SearchError,
    SingularityError,
    SingularityWarning,
    UnknownPointError,
)
from .indirect import initial_pose_gradient, solve_indirect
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

__version__ = "0.2.0"

__all__ = [
    "STATUSES",
    "Circle",
    "CircleObstacle",
    "Comparison",
    "Cost",
    "Costates",
    "DirectNLP",
    "Evaluation",
    "FileFormatError",
    "Gradient",
    "InvalidOptionError",
    "InvalidProblemError",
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
    "Trajectory",
    "UnknownPointError",
    "__version__",
    "build_direct",
    "compare",
    "examples",
    "initial_pose_gradient",
    "inverse_manipulability",
    "search_initial_pose",
    "solve_direct",
    "solve_indirect",
    "task_kinematics",
]
