"""What every figure of a motion shares: its axes and legend, the joint-limit bands and lines,
and the verdict's failed checks in the title and as red stretches of the curves."""

from __future__ import annotations

from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np

if TYPE_CHECKING:
    pass

from ...results.solution import Solution
from .. import marks as _marks

__all__ = [
    "FAULT_ARM",
    "FAULT_COLOR",
    "LIMIT_STYLE",
    "axes_for",
    "check_line",
    "fault_stretches",
    "faulty",
    "headline",
    "legend_outside",
    "limit_bands",
    "limit_lines",
    "problem_of",
]


LIMIT_STYLE = dict(color="tab:red", alpha=0.22, lw=0)

#: The color of whatever the verdict fails: the arm at those instants, the offending points, the
#: over-limit stretches of the joint curves (the arm's time colors, viridis, have no red).
FAULT_COLOR = "tab:red"

FAULT_ARM = "arm where a check fails"


def axes_for(ax, n_rows=1, figsize=(7, 4)):
    if ax is not None:
        return ax.figure, ax
    fig, ax = plt.subplots(n_rows, 1, figsize=figsize, constrained_layout=True)
    return fig, ax


def problem_of(sol: Solution):
    if sol.problem is None:
        raise ValueError("this Solution has no problem attached; load it with Solution.load(path, problem)")
    return sol.problem


def limit_bands(ax, lo, hi, t):
    """Shade beyond ``lo`` and beyond ``hi``; an infinite side (no limit there) is not drawn."""
    width = 0.15 * (hi - lo) + 0.2 if np.isfinite(hi - lo) else 0.5
    if np.isfinite(hi):
        ax.fill_between(t, hi, hi + width, **LIMIT_STYLE)
        ax.axhline(hi, color="tab:red", lw=0.8, ls="--")
    if np.isfinite(lo):
        ax.fill_between(t, lo - width, lo, **LIMIT_STYLE)
        ax.axhline(lo, color="tab:red", lw=0.8, ls="--")


def headline(mk: _marks.Marks | None) -> str:
    """``feasible`` / ``infeasible: <failed checks>`` (or why there is no verdict to show)."""
    return "verdict not measured (poses only)" if mk is None else mk.headline()


def faulty(mk: _marks.Marks | None, t: float) -> bool:
    """Whether a check fails at the verdict's instant nearest to ``t``."""
    return mk is not None and bool(mk.at(mk.index(t)))


def legend_outside(ax, **kw) -> None:
    """The axes' legend to the right of it, outside the data (constrained layout makes room)."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize="small", **kw)


def limit_lines(ax, pb, i: int) -> None:
    """Joint ``i``'s finite position limits as dashed red lines (gid ``"limit"``)."""
    if pb.joint_limits is None:
        return
    for bound in (pb.joint_limits[0][i], pb.joint_limits[1][i]):
        if np.isfinite(bound):
            ax.axhline(float(bound), color=FAULT_COLOR, lw=0.8, ls="--", gid="limit")


def fault_stretches(ax, mk: _marks.Marks, faults: list[_marks.Fault], series: np.ndarray) -> None:
    """Highlight the over-limit stretches of the joints' ``faults`` on a panel against time: the
    joint's curve ``series[joint]`` ((n, K): at the verdict's instants) drawn thick and red where
    it is beyond (gid ``"over limit"``), and the stretches shaded (``axvspan``, gid ``"fault span"``)."""
    for fault in faults:
        y = np.where(fault.over, series[fault.joint], np.nan)
        ax.plot(mk.t, y, "-", color=FAULT_COLOR, lw=3.5, alpha=0.9, gid="over limit", solid_capstyle="round")
        if fault.over.sum() == 1:  # one instant (a seam): a marker, or no line would show
            k = int(np.flatnonzero(fault.over)[0])
            ax.plot(mk.t[k], series[fault.joint][k], "o", color=FAULT_COLOR, ms=7, gid="over limit")
        for a, b in mk.spans(fault.over):
            ax.axvspan(a, b, color=FAULT_COLOR, alpha=0.12, lw=0, gid="fault span")


def check_line(mk: _marks.Marks | None, name: str, what: str) -> str:
    """One line on a check of the verdict for a panel's title: failed (where, how much, when), held
    or not measured."""
    if mk is None:
        return "verdict not measured (poses only)"
    if name not in mk.verdict:
        return f"no {what}"
    c = mk.verdict[name]
    if c.passed:
        return f"{name} held"
    worst = f", worst at t = {c.worst_time:.3g} s" if c.worst_time is not None else ""
    return f"{name} FAILED: {c.detail} by {c.value:.2g} {c.unit}{worst}"
