"""The results layer: the one result type every solver returns, its verdict and its trajectories.

:mod:`~redres.results.solution` (:class:`~redres.Solution` and its ``.npz`` file),
:mod:`~redres.results.measurement` (a motion's raw measures at every instant checked),
:mod:`~redres.results.verdict` (whether a motion keeps its limits, in natural units) and
:mod:`~redres.results.trajectory` (samples at a controller's rate, CSV and JSON).
"""

from typing import TYPE_CHECKING

from .._lazy import lazy_attributes

if TYPE_CHECKING:
    from .solution import STATUSES, Solution
    from .trajectory import SampledTrajectory, TrajectoryCheck
    from .verdict import Check, Tolerances, Verdict


__all__ = ["STATUSES", "Check", "SampledTrajectory", "Solution", "Tolerances", "TrajectoryCheck", "Verdict"]


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["STATUSES", "Solution"], ".solution"),
    **dict.fromkeys(["SampledTrajectory", "TrajectoryCheck"], ".trajectory"),
    **dict.fromkeys(["Check", "Tolerances", "Verdict"], ".verdict"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("measurement", "singular", "solution", "solution_file", "trajectory", "verdict")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
