r"""The direct method: a multiple-shooting transcription of the model, solved by an NLP backend.

- :mod:`~redres.solvers.direct.transcription`: the NLP (variables, cost, constraint groups) in
  the order a backend needs: ``"blocks"`` or stage by stage (``"stages"``);
- :mod:`~redres.solvers.direct.backends`: the NLP backends as plug-ins, one module each, each
  owning its options, defaults and status vocabulary: :mod:`~redres.solvers.direct.backends.ipopt`
  (the default) and :mod:`~redres.solvers.direct.backends.fatrop` (structure-exploiting);
- :mod:`~redres.solvers.direct.nlp`: :func:`build_direct`, the NLP built once per formulation
  and backend (its derivatives from the compiled kernels of :mod:`redres.solvers.kernels` where
  they serve);
- :mod:`~redres.solvers.direct.solve`: :func:`solve_direct`, registered as the solver
  ``"direct"``.

``solve_direct(problem, backend="fatrop", solver_options={...})`` selects a backend by its name.
"""

from typing import TYPE_CHECKING

from ..._lazy import lazy_attributes

if TYPE_CHECKING:
    from .backends import DEFAULT_BACKEND, NLPBackend, backend_names, get_backend
    from .nlp import CLOSURES, CONSTRAINTS, DirectNLP, build_direct, kernels_serve
    from .solve import solve_direct


__all__ = [
    "CLOSURES",
    "CONSTRAINTS",
    "DEFAULT_BACKEND",
    "DirectNLP",
    "NLPBackend",
    "backend_names",
    "build_direct",
    "get_backend",
    "kernels_serve",
    "solve_direct",
]


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["DEFAULT_BACKEND", "NLPBackend", "backend_names", "get_backend"], ".backends"),
    **dict.fromkeys(["CLOSURES", "CONSTRAINTS", "DirectNLP", "build_direct", "kernels_serve"], ".nlp"),
    **dict.fromkeys(["solve_direct"], ".solve"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("nlp", "solve", "transcription", "watch", "backends")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
