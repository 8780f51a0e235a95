"""Reading a URDF as shipped: its elements (:mod:`~redres.model.robots.urdf.elements`), the tree of
links and joints (:mod:`~redres.model.robots.urdf.reader`), a serial chain through it
(:mod:`~redres.model.robots.urdf.chain`), the capsules of its links' ``<collision>`` geometry
(:mod:`~redres.model.robots.urdf.collision`, STL meshes read by
:mod:`~redres.model.robots.urdf.stl`) and the CasADi Functions that
:meth:`SerialChain.from_urdf <redres.SerialChain.from_urdf>` is made of
(:mod:`~redres.model.robots.urdf.functions`), and the link pairs an SRDF disables
(:mod:`~redres.model.robots.urdf.srdf`).
"""

from typing import TYPE_CHECKING

from ...._lazy import lazy_attributes

if TYPE_CHECKING:
    from .chain import Chain
    from .collision import LinkVolume, fit_capsule
    from .elements import GEOMETRIES, Collision, Joint, rpy_matrix
    from .functions import chain_functions, urdf_limits
    from .reader import URDF, load
    from .srdf import disabled_pairs


__all__ = [
    "GEOMETRIES",
    "URDF",
    "Chain",
    "Collision",
    "Joint",
    "LinkVolume",
    "chain_functions",
    "disabled_pairs",
    "fit_capsule",
    "load",
    "rpy_matrix",
    "urdf_limits",
]


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["Chain"], ".chain"),
    **dict.fromkeys(["LinkVolume", "fit_capsule"], ".collision"),
    **dict.fromkeys(["Collision", "GEOMETRIES", "Joint", "rpy_matrix"], ".elements"),
    **dict.fromkeys(["chain_functions", "urdf_limits"], ".functions"),  # for SerialChain.from_urdf
    **dict.fromkeys(["URDF", "load"], ".reader"),
    **dict.fromkeys(["disabled_pairs"], ".srdf"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("chain", "collision", "elements", "functions", "reader", "srdf", "stl")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
