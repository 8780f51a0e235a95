"""Stage 2: the initial pose of least cost on the self-motion manifold Γ(x(t₀)).

:func:`search_initial_pose` (:mod:`~redres.drivers.stage2.search`) runs one method (one module
each in :mod:`~redres.drivers.stage2.methods`, found there by its module: grid, ep, cma, sweep,
multistart) over the :class:`~redres.SelfMotionManifold` (:mod:`~redres.drivers.stage2.manifold`)
through the runner (:mod:`~redres.drivers.stage2.runner`) and its checkpoint
(:mod:`~redres.drivers.stage2.checkpoint`), then refines its best as the method says
(:mod:`~redres.drivers.stage2.refine`), checks that its count resolves it
(:mod:`~redres.drivers.stage2.resolution`) and makes the answer feasible
(:mod:`~redres.drivers.stage2.result`).
"""

from typing import TYPE_CHECKING

from ..._lazy import lazy_attributes

if TYPE_CHECKING:
    from .checkpoint import Evaluation
    from .manifold import SelfMotionManifold
    from .methods import Method, get_method, method_names, register_method
    from .result import SearchResult
    from .search import Execution, SearchOptions, search_initial_pose


__all__ = [
    "Evaluation",
    "Execution",
    "Method",
    "SearchOptions",
    "SearchResult",
    "SelfMotionManifold",
    "get_method",
    "method_names",
    "register_method",
    "search_initial_pose",
]


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["Evaluation"], ".checkpoint"),
    **dict.fromkeys(["SelfMotionManifold"], ".manifold"),
    **dict.fromkeys(["Method", "get_method", "method_names", "register_method"], ".methods"),
    **dict.fromkeys(["SearchResult"], ".result"),
    **dict.fromkeys(["Execution", "SearchOptions", "search_initial_pose"], ".search"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = (
    "auto", "checkpoint", "cluster", "manifold", "refine", "resolution", "result", "runner", "search",
    "methods",
)  # fmt: skip

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
