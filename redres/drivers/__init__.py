"""The drivers: what solves many problems to answer one question.

:mod:`~redres.drivers.feasible` (constraints held by continuation), :mod:`~redres.drivers.stage2`
(the globally best initial pose) and :mod:`~redres.drivers.convergence` (Q*(N) as the grid is
refined). A driver selects its stage-1 solver by name (:mod:`redres.solvers`).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_attributes

if TYPE_CHECKING:
    from .convergence import ConvergenceStudy, convergence_study
    from .feasible import solve_feasible
    from .stage2 import (
        Evaluation,
        Execution,
        SearchOptions,
        SearchResult,
        SelfMotionManifold,
        search_initial_pose,
    )


__all__ = [
    "ConvergenceStudy",
    "Evaluation",
    "Execution",
    "SearchOptions",
    "SearchResult",
    "SelfMotionManifold",
    "convergence_study",
    "search_initial_pose",
    "solve_feasible",
]


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["ConvergenceStudy", "convergence_study"], ".convergence"),
    **dict.fromkeys(["solve_feasible"], ".feasible"),
    **dict.fromkeys(
        [
            "Evaluation",
            "Execution",
            "SearchOptions",
            "SearchResult",
            "SelfMotionManifold",
            "search_initial_pose",
        ],
        ".stage2",
    ),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("convergence", "feasible", "stage2")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
