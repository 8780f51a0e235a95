"""The stage-1 solvers, one module each behind one interface (:mod:`~redres.solvers.registry`).

:mod:`~redres.solvers.direct` (IPOPT multiple shooting; its compiled interval kernels in
:mod:`~redres.solvers.kernel_cache` (with :mod:`~redres.solvers.kernel_store`,
:mod:`~redres.solvers.kernel_build`, :mod:`~redres.solvers.kernel_nlp` and
:mod:`~redres.solvers.kernel_ship`), its thread- and Ctrl-C-safe calls in
:mod:`~redres.solvers.ipopt_call`), :mod:`~redres.solvers.indirect` (the paper's Pontryagin
method, Armijo, L-BFGS) and :mod:`~redres.solvers.baselines` (local resolution, for comparison).
"""

from .direct import DirectNLP, build_direct, solve_direct
from .indirect import initial_pose_gradient, solve_indirect
from .kernel_cache import compile_kernels
from .registry import SolverSpec, get_solver, register_solver, solver_names

__all__ = [
    "DirectNLP",
    "SolverSpec",
    "build_direct",
    "compile_kernels",
    "get_solver",
    "initial_pose_gradient",
    "register_solver",
    "solve_direct",
    "solve_indirect",
    "solver_names",
]
