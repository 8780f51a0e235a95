"""The stage-2 landscape Q*_min(α) over the self-motion manifold: what each evaluation is, and
its figure."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

if TYPE_CHECKING:
    pass

from ...results.solution import Solution
from .common import axes_for, legend_outside

__all__ = ["landscape_classes", "landscape_verdicts", "plot_landscape"]


#: How a stage-2 answer was made (``SearchResult.best_origin``), for the landscape's legend.
_ORIGINS = {
    "evaluation": "as solved",
    "refinement": "its pose refined",
    "penalties": "made feasible by raised penalties",
    "hard": "made feasible by hard constraints",
}


def landscape_classes(evaluations, verdicts: Sequence[bool | None] | None = None) -> dict[str, np.ndarray]:
    """What each stage-2 evaluation is, as :func:`plot_landscape` draws it: one boolean mask
    (len(evaluations),) per class, the classes disjoint and covering every evaluation.

    Solved (a finite Q*, drawn on the branch's curve): ``feasible`` (converged, and its motion's
    verdict holds), ``infeasible`` (converged, the verdict fails), ``unjudged`` (converged, no
    verdict), ``unconverged`` (a finite Q* from a solve that did not converge). Not solved (no
    Q*, a rug along the bottom): ``infeasible_start`` (θ(t₀) violates a joint limit or an
    obstacle, so it was skipped: status ``infeasible start``), ``unreachable`` (no pose has this
    α) and ``failed`` (the solve raised or returned no cost).

    Args:
        evaluations: The :class:`~redres.drivers.stage2.checkpoint.Evaluation` s.
        verdicts: Whether each motion's verdict holds (None: not judged); default each
            evaluation's own :attr:`~redres.drivers.stage2.checkpoint.Evaluation.feasible`
            (its verdict on the limits the problem penalizes only).
    """
    cost = np.array([e.cost for e in evaluations], dtype=float)
    converged = np.array([bool(e.converged) for e in evaluations], dtype=bool)
    verdict = [e.feasible for e in evaluations] if verdicts is None else list(verdicts)
    status = np.array([e.status for e in evaluations], dtype=object)
    solved = np.isfinite(cost)
    judged = np.array([v is not None for v in verdict], dtype=bool)
    feasible = np.array([v is True for v in verdict], dtype=bool)
    skipped = ~solved & (status == "infeasible start")
    unreachable = ~solved & (status == "unreachable")
    return {
        "feasible": solved & converged & feasible,
        "infeasible": solved & converged & judged & ~feasible,
        "unjudged": solved & converged & ~judged,
        "unconverged": solved & ~converged,
        "infeasible_start": skipped,
        "unreachable": unreachable,
        "failed": ~solved & ~skipped & ~unreachable,
    }


def landscape_verdicts(result) -> list[bool | None]:
    """Whether each evaluation's motion is feasible by its whole verdict, at the answer's
    tolerances, as :attr:`SearchResult.best <redres.SearchResult>` is judged: the motion is
    integrated again from its θ(t₀) and controls. An evaluation's own ``feasible`` judges only
    the limits the problem penalizes (a search ranks by those); it is used where the controls
    are not kept, or the result has no problem (``result.manifold.problem``)."""
    problem = getattr(getattr(result, "manifold", None), "problem", None)
    tolerances = result.best.tolerances
    out: list[bool | None] = []
    for e in result.evaluations:
        if problem is None or e.v is None or not np.isfinite(e.cost):
            out.append(e.feasible)
            continue
        info = dict(converged=e.converged, status=e.status, message="", solver="stage 2 evaluation")
        sol = Solution.from_controls(problem, e.v, theta0=e.theta0, tolerances=tolerances, **info)
        out.append(sol.feasible)
    return out


def _clear_bottom(ax, y: np.ndarray, share: float) -> None:
    """Lower the bottom of the y axis (linear or log) so that the data ``y`` start above the
    bottom ``share`` of the axes, where the rug of unsolved starts is drawn."""
    y = y[np.isfinite(y)]
    if not y.size:
        return
    log = ax.get_yscale() == "log"
    f = (lambda v: np.log(v)) if log else (lambda v: v)
    lo, hi = f(float(y.min())), f(ax.get_ylim()[1])
    if hi <= lo:
        hi = lo + 1.0
    bottom = (lo - share * hi) / (1.0 - share)
    ax.set_ylim(bottom=float(np.exp(bottom)) if log else float(bottom))


def plot_landscape(result, ax=None) -> Figure:
    """The stage-2 landscape Q*_min(α) over the self-motion manifold, each evaluation drawn as what
    it is (:func:`landscape_classes`) and the answer marked.

    On each branch's curve: a green dot where the solved motion is feasible (its whole verdict
    holds, :func:`landscape_verdicts`), a red cross where it fails, a hollow diamond where the
    solve did not converge. Starts that were not solved are a rug along the bottom, one row per
    branch in the branch's color: ``|`` where θ(t₀) itself violates a limit or an obstacle
    (skipped), ``1`` where no pose has this α, ``x`` where the solve failed. The star is
    ``result.best`` (gold when feasible, white when not; the legend says how it was made, and
    the title gives its verdict). The legend is outside the axes.

    Args:
        result: A :class:`~redres.SearchResult` (one-dimensional α).
    """
    fig, ax = axes_for(ax, figsize=(10, 4.5))
    ev = result.evaluations
    alpha = np.array([e.alpha[0] for e in ev], dtype=float)
    cost = np.array([e.cost for e in ev], dtype=float)
    branch = np.array([e.branch for e in ev])
    cls = landscape_classes(ev, landscape_verdicts(result))
    solved = np.isfinite(cost)
    styles = {  # class: (marker, style, legend label)
        "feasible": ("o", dict(ms=5, color="tab:green"), "solved: motion feasible (verdict holds)"),
        "infeasible": (
            "x",
            dict(ms=6, mew=1.6, color="tab:red"),
            "solved: motion infeasible (verdict fails)",
        ),
        "unjudged": ("o", dict(ms=5, mfc="none", color="tab:gray"), "solved: not judged"),
        "unconverged": ("D", dict(ms=5, mfc="none", color="tab:orange"), "solve did not converge"),
    }
    rugs = {
        "infeasible_start": ("|", "not solved: start pose violates a limit or an obstacle"),
        "unreachable": ("1", "not solved: no pose at this α"),
        "failed": ("x", "not solved: the solve failed"),
    }
    branches = sorted(set(branch.tolist()))
    for row, b in enumerate(branches):
        on = branch == b
        sel = on & solved
        order = np.argsort(alpha[sel])
        (curve,) = ax.plot(alpha[sel][order], cost[sel][order], "-", lw=1, label=f"branch {b:+d}")
        for name, (marker, style, _) in styles.items():
            pick = on & cls[name]
            ax.plot(alpha[pick], cost[pick], marker, ls="none", gid=f"landscape {name}", **style)
        for name, (marker, _) in rugs.items():
            pick = on & cls[name]
            rug = np.full(pick.sum(), 0.03 + 0.045 * row)  # axes fraction: a row per branch
            ax.plot(alpha[pick], rug, marker, ms=9, mew=1.4, color=curve.get_color(),
                    transform=ax.get_xaxis_transform(), gid=f"landscape {name}")  # fmt: skip
    for name, (marker, style, label) in styles.items():  # the legend: the classes that occur
        if cls[name].any():
            ax.plot([], [], marker, ls="none", label=label, **style)
    for name, (marker, label) in rugs.items():
        if cls[name].any():
            ax.plot([], [], marker, ms=9, mew=1.4, color="k", ls="none", label=f"{label} (a row per branch)")
    best = result.best
    ok = bool(best.feasible)
    origin = _ORIGINS.get(result.best_origin, result.best_origin)
    star = f"best: {'feasible' if ok else 'infeasible'}, Q* = {best.cost:.4g} ({origin})"
    ax.plot(result.alpha[0], best.cost, "*", ms=18, mec="k", color="gold" if ok else "white",
            gid="landscape best", label=star)  # fmt: skip
    if (cost[solved] > 0).all() and best.cost > 0:
        ax.set_yscale("log")
    _clear_bottom(ax, np.append(cost[solved], best.cost), 0.06 + 0.045 * len(branches))
    ax.set_xlabel("α: absolute angle of the last link at t₀ [rad]")
    ax.set_ylabel("Q*_min(α)")
    ax.grid(alpha=0.3, which="both")
    legend_outside(ax)
    verdict = "feasible" if ok else "infeasible: " + ", ".join(c.name for c in best.verdict.failed)
    ax.set_title(f"stage 2 landscape ({result.method}, {len(ev)} evaluations)\nbest: {verdict}")
    return fig
