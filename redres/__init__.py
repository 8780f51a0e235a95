"""redres: global resolution of kinematic redundancy as an optimal-control problem."""

from . import examples
from .compare import Comparison, compare
from .direct import DirectNLP, build_direct, solve_direct
from .exceptions import (
    FileFormatError,
    InvalidOptionError,
    InvalidProblemError,
    PoseError,
    RedresError,
    SingularityError,
    SingularityWarning,
    UnknownPointError,
)
from .indirect import initial_pose_gradient, solve_indirect
from .manifold import SelfMotionManifold
from .model import Model
from .obstacles import CircleObstacle, Obstacle, SegmentObstacle, SphereObstacle
from .problem import Problem, inverse_manipulability
from .robots import PlanarArm, Robot, SerialChain
from .search import Evaluation, SearchResult, search_initial_pose
from .solution import Solution
from .tasks import Circle, PoseTask, Task

__version__ = "0.1.0"

__all__ = [
    "Circle",
    "CircleObstacle",
    "Comparison",
    "DirectNLP",
    "Evaluation",
    "FileFormatError",
    "InvalidOptionError",
    "InvalidProblemError",
    "Model",
    "Obstacle",
    "PlanarArm",
    "PoseError",
    "PoseTask",
    "Problem",
    "RedresError",
    "Robot",
    "SearchResult",
    "SegmentObstacle",
    "SelfMotionManifold",
    "SerialChain",
    "SingularityError",
    "SingularityWarning",
    "Solution",
    "SphereObstacle",
    "Task",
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
]
