"""The model layer: robots, tasks, the work cell, the validated Problem and its symbolic Model.

Nothing here solves anything. Packages, one concept each:

- :mod:`redres.model.robots`: the Robot base, PlanarArm, SerialChain, and the URDF reader
  (:mod:`redres.model.robots.urdf`);
- :mod:`redres.model.tasks`: Task, Circle, PoseTask, AxisTask, PathTask, and a robot driving a
  task (its error and Jacobian, the projection onto the self-motion manifold);
- :mod:`redres.model.world`: the link capsules, the obstacles (one module per shape), self-collision,
  and the signed distances between them (:mod:`redres.model.world.geometry`);
- :mod:`redres.model.ik`: inverse kinematics and start poses;
- :mod:`redres.model.problem`: the immutable Problem, the checks of its fields, its settings
  groups, the estimate of what a direct solve needs;
- :mod:`redres.model.symbolic`: the CasADi Model built once per problem, its terms, the null-space
  basis of the controls, their hold, the one sampler between the nodes, its store and result
  types.

Each public name is imported from its package (``from redres.model.world import BoxObstacle``)
or from :mod:`redres` itself.
"""

import warnings
from typing import TYPE_CHECKING

from .._lazy import lazy_attributes

if TYPE_CHECKING:
    from . import ik, problem, robots, symbolic, tasks, world


__all__ = ["ik", "problem", "robots", "symbolic", "tasks", "world"]

#: The names that redres 0.4 exported from ``redres.model``, and the package that holds each now.
_MOVED = {
    name: package
    for package, names in {
        "ik": "IKCandidate IKResult inverse_kinematics start_pose",
        "problem": "Numerics Penalties Problem inverse_manipulability",
        "robots": "PlanarArm Robot SerialChain",
        "symbolic": "FUNCTION_OPTIONS SAMPLES_PER_INTERVAL Cost Costates Gradient Model Samples Trajectory",
        "tasks": "AxisTask Circle PathTask PoseTask Task TaskKinematics task_kinematics",
        "world": "BallObstacle BoxObstacle Capsule CapsuleObstacle CircleObstacle HalfSpaceObstacle Obstacle "
        "SegmentObstacle SelfCollision SphereObstacle",
    }.items()
    for name in names.split()
}


def _deprecated(name: str):
    """redres 0.4's ``redres.model.<name>``, with a DeprecationWarning naming its package now."""
    if name not in _MOVED:
        raise AttributeError(f"module 'redres.model' has no attribute {name!r}")
    where = f"redres.model.{_MOVED[name]}"
    warnings.warn(
        f"redres.model.{name} is now {where}.{name} (or redres.{name})", DeprecationWarning, stacklevel=3
    )
    return getattr(__getattr__(_MOVED[name]), name)


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("ik", "problem", "robots", "symbolic", "tasks", "world")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES, _deprecated)
