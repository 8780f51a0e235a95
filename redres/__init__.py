"""redres: global resolution of kinematic redundancy as an optimal-control problem."""

from . import examples
from .exceptions import (
    FileFormatError,
    InvalidOptionError,
    InvalidProblemError,
    PoseError,
    RedresError,
    SingularityError,
    UnknownPointError,
)
from .model import Model
from .obstacles import CircleObstacle, SphereObstacle
from .problem import Problem, inverse_manipulability
from .robots import PlanarArm, Robot
from .tasks import Circle, Task

__version__ = "0.1.0"

__all__ = [
    "Circle",
    "CircleObstacle",
    "FileFormatError",
    "InvalidOptionError",
    "InvalidProblemError",
    "Model",
    "PlanarArm",
    "PoseError",
    "Problem",
    "RedresError",
    "Robot",
    "SingularityError",
    "SphereObstacle",
    "Task",
    "UnknownPointError",
    "__version__",
    "examples",
    "inverse_manipulability",
]
