"""The work cell: the robot's link capsules, the obstacles they stay out of, self-collision, and
the signed distances between them (:mod:`redres.model.world.geometry`).

Every obstacle is one class (:class:`Obstacle`; the world's volumes are :class:`Solid`\\ s) that
measures itself against the robot, one module per shape: :mod:`~redres.model.world.ball`,
:mod:`~redres.model.world.capsule_obstacle`, :mod:`~redres.model.world.half_space`,
:mod:`~redres.model.world.box`; :mod:`~redres.model.world.self_collision` keeps the robot's own
capsules (:mod:`~redres.model.world.capsule`) apart.
"""

from .ball import BallObstacle, CircleObstacle, SegmentObstacle, SphereObstacle
from .box import BoxObstacle
from .capsule import Capsule
from .capsule_obstacle import CapsuleObstacle
from .half_space import HalfSpaceObstacle
from .obstacle import Obstacle, Solid
from .self_collision import SelfCollision

__all__ = [
    "BallObstacle",
    "BoxObstacle",
    "Capsule",
    "CapsuleObstacle",
    "CircleObstacle",
    "HalfSpaceObstacle",
    "Obstacle",
    "SegmentObstacle",
    "SelfCollision",
    "Solid",
    "SphereObstacle",
]
