"""Robots: kinematics only, as CasADi functions of the joint angles.

The base :class:`Robot` (:mod:`~redres.model.robots.robot`: named points, limits, Jacobians), the
planar :class:`PlanarArm` (:mod:`~redres.model.robots.planar`) and the spatial
:class:`SerialChain` (:mod:`~redres.model.robots.serial_chain`: from Denavit–Hartenberg
parameters or a URDF, :mod:`~redres.model.robots.urdf`), with the joint frames they share
(:mod:`~redres.model.robots.frames`).
"""

from .planar import PlanarArm
from .robot import Robot
from .serial_chain import SerialChain

__all__ = ["PlanarArm", "Robot", "SerialChain"]
