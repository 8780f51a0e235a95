"""Reading a URDF as shipped: its elements (:mod:`~redres.model.robots.urdf.elements`), the tree of
links and joints (:mod:`~redres.model.robots.urdf.reader`), a serial chain through it
(:mod:`~redres.model.robots.urdf.chain`), the capsules of its links' ``<collision>`` geometry
(:mod:`~redres.model.robots.urdf.collision`) and the CasADi Functions that
:meth:`SerialChain.from_urdf <redres.SerialChain.from_urdf>` is made of
(:mod:`~redres.model.robots.urdf.functions`).
"""

from .chain import Chain
from .collision import LinkVolume, fit_capsule
from .elements import GEOMETRIES, Collision, Joint, rpy_matrix
from .reader import URDF, load

__all__ = [
    "GEOMETRIES",
    "URDF",
    "Chain",
    "Collision",
    "Joint",
    "LinkVolume",
    "fit_capsule",
    "load",
    "rpy_matrix",
]
