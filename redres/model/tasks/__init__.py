"""Tasks: what the end effector follows, x(t) and ẋ(t) as CasADi functions of t.

:class:`Task` and the ready ones (:class:`Circle`, :class:`PoseTask` with an orientation,
:class:`AxisTask` with a tool axis) in :mod:`~redres.model.tasks.task`; :class:`PathTask` from
waypoints or a CSV file in :mod:`~redres.model.tasks.path` (its splines, blended corners, file
reading and orientations in :mod:`~redres.model.tasks.splines`,
:mod:`~redres.model.tasks.corners`, :mod:`~redres.model.tasks.waypoints` and
:mod:`~redres.model.tasks.rotations`); a robot driving a task, its error and Jacobian and the
projection onto the self-motion manifold, in :mod:`~redres.model.tasks.kinematics`.
"""

from typing import TYPE_CHECKING

from ..._lazy import lazy_attributes

if TYPE_CHECKING:
    from .kinematics import TaskKinematics, task_kinematics
    from .path import PathTask
    from .task import AxisTask, Circle, PoseTask, Task


__all__ = ["AxisTask", "Circle", "PathTask", "PoseTask", "Task", "TaskKinematics", "task_kinematics"]


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["TaskKinematics", "task_kinematics"], ".kinematics"),
    **dict.fromkeys(["PathTask"], ".path"),
    **dict.fromkeys(["AxisTask", "Circle", "PoseTask", "Task"], ".task"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("corners", "kinematics", "path", "rotations", "splines", "task", "waypoints")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
