"""The stage-1 solvers, one module each behind one interface (:mod:`~redres.solvers.registry`).

:mod:`~redres.solvers.direct` (multiple shooting with an NLP backend: IPOPT, fatrop),
:mod:`~redres.solvers.indirect` (the paper's Pontryagin method and its variants: Armijo, L-BFGS)
and :mod:`~redres.solvers.baselines` (local resolution, for comparison). The compiled interval
kernels of the direct method are behind one door, :mod:`~redres.solvers.kernels`; the
thread- and Ctrl-C-safe calls of an ``nlpsol`` in :mod:`~redres.solvers.ipopt_call`.
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_attributes

if TYPE_CHECKING:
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


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["DirectNLP", "backend_names", "build_direct", "solve_direct"], ".direct"),
    **dict.fromkeys(["initial_pose_gradient", "solve_indirect"], ".indirect"),
    **dict.fromkeys(["compile_kernels"], ".kernels"),
    **dict.fromkeys(
        ["DEFAULT_SOLVER", "SolverSpec", "get_solver", "register_solver", "solver_names"], ".registry"
    ),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("baselines", "cycle", "indirect", "ipopt_call", "registry", "screening", "direct", "kernels")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
