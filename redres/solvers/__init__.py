"""The stage-1 solvers, one module each behind one interface (:mod:`~redres.solvers.registry`).

:mod:`~redres.solvers.direct` (multiple shooting with an NLP backend: IPOPT, fatrop),
:mod:`~redres.solvers.indirect` (the paper's Pontryagin method and its variants: Armijo, L-BFGS)
and :mod:`~redres.solvers.baselines` (local resolution, for comparison). The compiled interval
kernels of the direct method are behind one door, :mod:`~redres.solvers.kernels`; the
thread- and Ctrl-C-safe calls of an ``nlpsol`` in :mod:`~redres.solvers.ipopt_call`.
"""

from .direct import DirectNLP, backend_names, build_direct, solve_direct
from .indirect import initial_pose_gradient, solve_indirect
from .kernels import compile_kernels
from .registry import DEFAULT_SOLVER, SolverSpec, get_solver, register_solver, solver_names

__all__ = [
    "DEFAULT_SOLVER",
    "DirectNLP",
    "SolverSpec",
    "backend_names",
    "build_direct",
    "compile_kernels",
    "get_solver",
    "initial_pose_gradient",
    "register_solver",
    "solve_direct",
    "solve_indirect",
    "solver_names",
]
