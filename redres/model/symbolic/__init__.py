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

from .model import FUNCTION_OPTIONS, Model
from .results import Cost, Costates, Gradient, Trajectory
from .sampling import SAMPLES_PER_INTERVAL, Samples

__all__ = [
    "FUNCTION_OPTIONS",
    "SAMPLES_PER_INTERVAL",
    "Cost",
    "Costates",
    "Gradient",
    "Model",
    "Samples",
    "Trajectory",
]
