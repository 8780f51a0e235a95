"""The results layer: the one result type every solver returns, its verdict and its trajectories.

:mod:`~redres.results.solution` (:class:`~redres.Solution` and its ``.npz`` file),
:mod:`~redres.results.verdict` (whether a motion keeps its limits, in natural units) and
:mod:`~redres.results.trajectory` (samples at a controller's rate, CSV and JSON).
"""

from .solution import STATUSES, Solution
from .trajectory import SampledTrajectory, TrajectoryCheck
from .verdict import Check, Tolerances, Verdict

__all__ = ["STATUSES", "Check", "SampledTrajectory", "Solution", "Tolerances", "TrajectoryCheck", "Verdict"]
