"""``method="auto"``: the stage-2 method a problem's self-motion manifold calls for.

The rule, from the measurements in ``redres bench`` (section ``stage2 auto``; the numbers are in
the README):

=====================================  ==============  ============================================
the manifold                           method          why
=====================================  ==============  ============================================
nothing to search (every self-motion   ``grid``        one pose: the joints left move no task point
is an idle joint)
a planar 3-link arm's closed form      ``grid``        the paper's own search; its 2 × 72 poses are
(analytic, n − m = 1)                                  mostly outside the limits and cost no solve
traced self-motion curves (n − m = 1)  ``sweep``       every component walked with warm starts:
                                                       the Panda pose task in 16 solves where the
                                                       grid needs 576
a chart (n − m >= 2), a solver that    ``multistart``  free-pose solves from poses spread over all
optimizes θ(t₀) itself (direct)                        of Γ, not one chart; no grid of 6^(n − m)
a chart, another solver (indirect)     ``ep``          a budget of stage-1 solves, any dimension
=====================================  ==============  ============================================

Joints that move no task point (idle joints, :func:`~redres.drivers.stage2.manifold.idle_joints`)
are left out of the manifold before the rule applies.
"""

from __future__ import annotations

from .manifold import SelfMotionManifold

__all__ = ["choose_method"]


def choose_method(manifold: SelfMotionManifold, free_initial_pose: bool) -> str:
    """The method of ``method="auto"`` for ``manifold`` (see the module docstring).

    Args:
        manifold: The manifold to search.
        free_initial_pose: Whether the stage-1 solver optimizes θ(t₀) itself.
    """
    if manifold.dim == 0 or manifold.kind == "analytic":
        return "grid"
    if manifold.dim == 1 and manifold.traced:
        return "sweep"
    return "multistart" if free_initial_pose else "ep"
