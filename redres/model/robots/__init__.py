"""Robots: kinematics only, as CasADi functions of the joint angles.

The base :class:`Robot` (:mod:`~redres.model.robots.robot`: named points, limits, Jacobians), the
planar :class:`PlanarArm` (:mod:`~redres.model.robots.planar`) and the spatial
:class:`SerialChain` (:mod:`~redres.model.robots.serial_chain`: from Denavit–Hartenberg
parameters or a URDF, :mod:`~redres.model.robots.urdf`), with the joint frames they share
(:mod:`~redres.model.robots.frames`).
"""

from typing import TYPE_CHECKING

from ..._lazy import lazy_attributes

if TYPE_CHECKING:
    from .planar import PlanarArm
    from .robot import Robot
    from .serial_chain import SerialChain


__all__ = ["PlanarArm", "Robot", "SerialChain"]


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["PlanarArm"], ".planar"),
    **dict.fromkeys(["Robot"], ".robot"),
    **dict.fromkeys(["SerialChain"], ".serial_chain"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("frames", "planar", "robot", "serial_chain", "urdf")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
