"""The work cell: the robot's link capsules, the obstacles they stay out of, self-collision, and
the signed distances between them (:mod:`redres.model.world.geometry`).

Every obstacle is one class that measures itself against the robot and says what a figure draws
of it (:class:`Obstacle`, :mod:`~redres.model.world.obstacle`; the volumes of the world that the
link capsules (:mod:`~redres.model.world.capsule`) stay out of are :class:`Solid`\\ s, each its
distance to a capsule, its :class:`Drawing` (:mod:`~redres.model.world.drawing`) and its name),
one module per shape: :mod:`~redres.model.world.ball`, :mod:`~redres.model.world.box`,
:mod:`~redres.model.world.capsule_obstacle`, :mod:`~redres.model.world.cylinder`,
:mod:`~redres.model.world.half_space`;
:mod:`~redres.model.world.self_collision` keeps the robot's own capsules apart. A new shape is
one such module and its line below (and in :mod:`redres`).

``SphereObstacle``, ``CircleObstacle`` and ``SegmentObstacle`` are deprecated spellings of
:class:`BallObstacle` against a robot point or segment (redres < 0.5).
"""

from typing import TYPE_CHECKING

from ..._lazy import lazy_attributes

if TYPE_CHECKING:
    from .ball import BallObstacle, CircleObstacle, SegmentObstacle, SphereObstacle
    from .box import BoxObstacle
    from .capsule import Capsule
    from .capsule_obstacle import CapsuleObstacle
    from .cylinder import CylinderObstacle
    from .drawing import Drawing
    from .half_space import HalfSpaceObstacle
    from .obstacle import Obstacle, Solid
    from .self_collision import SelfCollision


__all__ = [
    "BallObstacle",
    "BoxObstacle",
    "Capsule",
    "CapsuleObstacle",
    "CircleObstacle",
    "CylinderObstacle",
    "Drawing",
    "HalfSpaceObstacle",
    "Obstacle",
    "SegmentObstacle",
    "SelfCollision",
    "Solid",
    "SphereObstacle",
]


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["BallObstacle", "CircleObstacle", "SegmentObstacle", "SphereObstacle"], ".ball"),
    **dict.fromkeys(["BoxObstacle"], ".box"),
    **dict.fromkeys(["Capsule"], ".capsule"),
    **dict.fromkeys(["CapsuleObstacle"], ".capsule_obstacle"),
    **dict.fromkeys(["CylinderObstacle"], ".cylinder"),
    **dict.fromkeys(["Drawing"], ".drawing"),
    **dict.fromkeys(["HalfSpaceObstacle"], ".half_space"),
    **dict.fromkeys(["Obstacle", "Solid"], ".obstacle"),
    **dict.fromkeys(["SelfCollision"], ".self_collision"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = (
    "ball",
    "box",
    "capsule",
    "capsule_obstacle",
    "cylinder",
    "drawing",
    "half_space",
    "obstacle",
    "screening",
    "self_collision",
    "geometry",
)

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
