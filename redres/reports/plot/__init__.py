"""Figures and animations of solutions (the only package that imports matplotlib).

Every function returns the :class:`matplotlib.figure.Figure` it drew on (or the animation),
so that notebooks show it and scripts can ``fig.savefig(...)`` it.

Every figure of a motion shows its verdict (:mod:`redres.reports.marks`: each failed check, where
and when): the arm red at the instants a check fails, with the offending joint, link or point
marked, and at each failed check's worst instant; the over-limit stretches of the joint and rate
curves red and shaded, beside the limit lines; ``feasible`` or ``infeasible: <failed checks>``
in the title. Legends sit outside the axes, where they cover no data.

Its modules: :mod:`~redres.reports.plot.common` (what the figures share: axes, legends, limit
bands and the verdict's stretches), :mod:`~redres.reports.plot.curves` (joint curves, overlays,
convergence and the Solution's figure), :mod:`~redres.reports.plot.arm` (the arm in its work
cell, animated) and :mod:`~redres.reports.plot.landscape` (stage 2's landscape).
"""

from .arm import animate, plot_arm
from .curves import plot_convergence, plot_joint_angles, plot_joint_rates, plot_overlay, plot_solution
from .landscape import landscape_classes, landscape_verdicts, plot_landscape

__all__ = [
    "animate",
    "landscape_classes",
    "landscape_verdicts",
    "plot_arm",
    "plot_convergence",
    "plot_joint_angles",
    "plot_joint_rates",
    "plot_landscape",
    "plot_overlay",
    "plot_solution",
]
