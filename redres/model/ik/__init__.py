"""Inverse kinematics and start poses: a pose on the task for any reachable point.

:func:`inverse_kinematics` (:mod:`~redres.model.ik.inverse`) puts the end effector at a position
(and an orientation, or a tool axis along a direction) within the joint limits and clear of
obstacles; :func:`start_pose` (:mod:`~redres.model.ik.start`) chooses the pose on the self-motion
manifold Γ(x(t₀)) nearest to a home pose. Their iterations are in :mod:`~redres.model.ik.steps`,
the errors they drive to zero in :mod:`~redres.model.ik.targets`, their argument checks and
messages in :mod:`~redres.model.ik.checks`.
"""

from typing import TYPE_CHECKING

from ..._lazy import lazy_attributes

if TYPE_CHECKING:
    from .inverse import IKCandidate, IKResult, inverse_kinematics
    from .start import start_pose


__all__ = ["IKCandidate", "IKResult", "inverse_kinematics", "start_pose"]


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["IKCandidate", "IKResult", "inverse_kinematics"], ".inverse"),
    **dict.fromkeys(["start_pose"], ".start"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("checks", "inverse", "start", "steps", "targets")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
