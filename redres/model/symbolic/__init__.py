"""The symbolic model of a problem, built once (:class:`Model`, :mod:`~redres.model.symbolic.model`).

Its parts: the formulation's terms (:mod:`~redres.model.symbolic.terms`), the null-space basis
of the controls (:mod:`~redres.model.symbolic.null_space`, with the written-out factorizations of
:mod:`~redres.model.symbolic.cholesky`), the hold of the controls between the nodes
(:mod:`~redres.model.symbolic.hold`), the one sampler between the nodes and the verdict's
measures (:mod:`~redres.model.symbolic.sampling`), the memo and export of a built model
(:mod:`~redres.model.symbolic.store`), the result types of its evaluations
(:mod:`~redres.model.symbolic.results`), and what it reads of a problem
(:mod:`~redres.model.symbolic.protocols`).
"""

import warnings
from typing import TYPE_CHECKING

from ..._lazy import lazy_attributes

if TYPE_CHECKING:
    from .model import FUNCTION_OPTIONS, Model
    from .results import Cost, Costates, Gradient, Rollout
    from .sampling import SAMPLES_PER_INTERVAL, Samples


__all__ = [
    "FUNCTION_OPTIONS",
    "SAMPLES_PER_INTERVAL",
    "Cost",
    "Costates",
    "Gradient",
    "Model",
    "Rollout",
    "Samples",
]


def _deprecated(name: str):
    """``Trajectory``, the name of :class:`Rollout` in redres < 0.5, with a DeprecationWarning."""
    if name == "Trajectory":
        warnings.warn("Trajectory is now Rollout (the model's motion on the grid)", DeprecationWarning, 3)
        return __getattr__("Rollout")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["FUNCTION_OPTIONS", "Model"], ".model"),
    **dict.fromkeys(["Cost", "Costates", "Gradient", "Rollout"], ".results"),
    **dict.fromkeys(["SAMPLES_PER_INTERVAL", "Samples"], ".sampling"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = (
    "cholesky",
    "hold",
    "model",
    "null_space",
    "protocols",
    "results",
    "sampling",
    "store",
    "terms",
)

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES, _deprecated)
