"""Tasks: what the end effector follows, x(t) and ẋ(t) as CasADi functions of t.

:class:`Task` and the ready ones (:class:`Circle`, :class:`PoseTask` with an orientation,
:class:`AxisTask` with a tool axis) in :mod:`~redres.model.tasks.task`; :class:`PathTask` from
waypoints or a CSV file in :mod:`~redres.model.tasks.path` (its splines, blended corners, file
reading and orientations in :mod:`~redres.model.tasks.splines`,
:mod:`~redres.model.tasks.corners`, :mod:`~redres.model.tasks.waypoints` and
:mod:`~redres.model.tasks.rotations`); a robot driving a task, its error and Jacobian and the
projection onto the self-motion manifold, in :mod:`~redres.model.tasks.kinematics`.
"""

from .kinematics import TaskKinematics, task_kinematics
from .path import PathTask
from .task import AxisTask, Circle, PoseTask, Task

__all__ = ["AxisTask", "Circle", "PathTask", "PoseTask", "Task", "TaskKinematics", "task_kinematics"]
