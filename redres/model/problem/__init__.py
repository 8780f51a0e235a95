"""The Problem: an immutable, validated record of the paper's formulation.

:class:`Problem` (:mod:`~redres.model.problem.problem`), the checks of its fields
(:mod:`~redres.model.problem.checks`, with the paper's pose cost :func:`inverse_manipulability`),
its settings groups (:mod:`~redres.model.problem.settings`) and the estimate of what a direct
solve of it needs (:mod:`~redres.model.problem.resources`).
"""

from .checks import inverse_manipulability
from .problem import Problem, describe_differences
from .settings import Numerics, Penalties

__all__ = ["Numerics", "Penalties", "Problem", "describe_differences", "inverse_manipulability"]
