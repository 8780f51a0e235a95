"""The Problem: an immutable, validated record of the paper's formulation.

:class:`Problem` (:mod:`~redres.model.problem.problem`), the checks of its fields
(:mod:`~redres.model.problem.checks`, with the paper's pose cost :func:`inverse_manipulability`),
its settings groups (:mod:`~redres.model.problem.settings`), the estimate of what a direct
solve of it needs (:mod:`~redres.model.problem.resources`) and its summary as numbers
(:mod:`~redres.model.problem.summary`).
"""

from typing import TYPE_CHECKING

from ..._lazy import lazy_attributes

if TYPE_CHECKING:
    from .checks import inverse_manipulability
    from .problem import Problem
    from .settings import Numerics, Penalties
    from .summary import describe_differences


__all__ = ["Numerics", "Penalties", "Problem", "describe_differences", "inverse_manipulability"]


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["inverse_manipulability"], ".checks"),
    **dict.fromkeys(["Problem"], ".problem"),
    **dict.fromkeys(["describe_differences"], ".summary"),
    **dict.fromkeys(["Numerics", "Penalties"], ".settings"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("checks", "problem", "resources", "settings", "summary")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
