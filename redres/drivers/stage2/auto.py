"""``method="auto"``: the stage-2 method a problem's self-motion manifold calls for.

The rule, from the measurements of ``redres bench --only auto`` (and the README's table):

=====================================  ==============  ============================================
the manifold                           method          why
=====================================  ==============  ============================================
nothing to search (every self-motion   ``grid``        one pose: the joints left move no task point
is an idle joint)
a self-motion curve (n − m = 1: a     ``sweep``       every component walked with warm starts:
planar 3-link arm's closed form, or                    the paper's example in 16 solves where the
the traced curves of any arm)                          grid needs 144 (the same optimum), the
                                                       Panda pose task in 16 where the grid
                                                       needs 576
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
    if manifold.dim == 0:
        return "grid"
    if manifold.dim == 1 and (manifold.traced or manifold.kind == "analytic"):
        return "sweep"
    return "multistart" if free_initial_pose else "ep"
