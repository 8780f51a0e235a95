"""The drivers: what solves many problems to answer one question.

:mod:`~redres.drivers.feasible` (constraints held by continuation), :mod:`~redres.drivers.stage2`
(the globally best initial pose) and :mod:`~redres.drivers.convergence` (Q*(N) as the grid is
refined). A driver selects its stage-1 solver by name (:mod:`redres.solvers`).
"""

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
