"""Joint curves of a motion (angles, rates) against their limits, two motions overlaid, a
convergence study, and the Solution's summary figure."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

if TYPE_CHECKING:
    pass

from ...results.solution import Solution
from ...results.trajectory import joint_units
from .. import marks as _marks
from .arm import plot_arm
from .common import (
    axes_for,
    check_line,
    fault_stretches,
    headline,
    legend_outside,
    limit_bands,
    limit_lines,
    problem_of,
)

__all__ = ["plot_convergence", "plot_joint_angles", "plot_joint_rates", "plot_overlay", "plot_solution"]


def plot_joint_angles(sol: Solution, ax=None, label: str | None = None) -> Figure:
    """Joint angles θ_i(t) [rad] against time, with the joint-limit bands shaded; each axis is
    labelled by the joint's name (:attr:`redres.Robot.joint_names`).

    A joint without a limit on a side (±inf) has no band there, and that side of its axis
    follows the data; a limited side shows the motion beyond it too. Where the verdict finds a
    joint beyond its limit (at the nodes or the samples between them), that stretch of the motion
    is drawn thick and red (gid ``"over limit"``) and shaded (gid ``"fault span"``); an open cycle
    is a red dot at t_f. The first axes' title says whether ``joint_limits`` held, or where it
    failed, by how much and when.

    Args:
        sol: The solution.
        ax: One axes per joint (a sequence), or None for a new figure.
        label: Legend label.
    """
    pb = problem_of(sol)
    if ax is None:
        fig, axs = plt.subplots(pb.n, 1, figsize=(7, 1.6 * pb.n + 0.6), sharex=True, constrained_layout=True)
    else:
        axs = np.atleast_1d(ax)
        fig = axs[0].figure
    axs = np.atleast_1d(axs)
    units = joint_units(pb.robot, pb.n)
    mk = _marks.marks_of(sol)
    for i, a in enumerate(axs[: pb.n]):
        a.plot(sol.t, sol.theta[:, i], label=label or sol.label)
        if pb.joint_limits is not None:
            lo, hi = float(pb.joint_limits[0][i]), float(pb.joint_limits[1][i])
            limit_bands(a, lo, hi, sol.t)
            q = sol.theta[:, i] if mk is None else mk.theta[:, i]  # beyond a limit between the nodes too
            a.set_ylim(
                (min(lo, q.min()) if np.isfinite(lo) else sol.theta[:, i].min()) - 0.3,
                (max(hi, q.max()) if np.isfinite(hi) else sol.theta[:, i].max()) + 0.3,
            )
        if mk is not None:
            fault_stretches(a, mk, mk.where(("joint_limits", "periodicity"), joint=i), mk.theta.T)
        a.set_ylabel(f"{pb.robot.joint_names[i]} [{units[i]}]")
        a.grid(alpha=0.3)
    axs[min(pb.n, len(axs)) - 1].set_xlabel("t [s]")
    axs[0].set_title(
        "joint angles (shaded: beyond the joint limits)\n" + check_line(mk, "joint_limits", "joint limits")
    )
    return fig


def plot_joint_rates(sol: Solution, ax=None, label: str | None = None) -> Figure:
    """Joint rates θ̇_i(t) [rad/s] against time, with the velocity-limit bands shaded.

    The rates are continuous (the controls are a first-order hold): they are drawn from the
    model integrated at eight samples per interval (:meth:`Solution.sample`), not from the nodes.
    The limits are dashed lines; where the verdict finds a rate beyond its limit, that stretch is
    drawn thick and red (gid ``"over limit"``) and shaded (gid ``"fault span"``), and the title
    says where ``velocity_limits`` failed. The legend is outside the axes, on the right.
    """
    pb = problem_of(sol)
    fig, ax = axes_for(ax)
    traj = sol.sample(rate=8.0 / pb.h)
    for i in range(pb.n):
        ax.plot(traj.t, traj.qd[:, i], label=traj.joint_names[i] + (f" ({label})" if label else ""))
    if pb.velocity_limits is not None:
        lo, hi = pb.velocity_limits
        for b_lo, b_hi in {(float(a), float(b)) for a, b in zip(lo, hi, strict=True)}:
            limit_bands(ax, b_lo, b_hi, sol.t)
    mk = _marks.marks_of(sol)
    if mk is not None:
        rates = np.asarray(sol.measurement.rate, float)  # the verdict's rates at its instants
        faults = mk.where(("velocity_limits", "rate_periodicity"))
        fault_stretches(ax, mk, faults, rates)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint rate [rad/s]")
    ax.set_title(
        "joint rates (shaded: beyond the velocity limits)\n"
        + check_line(mk, "velocity_limits", "velocity limits")
    )
    ax.grid(alpha=0.3)
    legend_outside(ax)
    return fig


def plot_convergence(
    *sols: Solution, labels: Sequence[str] | None = None, reference: float | None = None
) -> Figure:
    """Q* and T_c against iteration (log scales) for one or several iterative solutions.

    Args:
        *sols: Solutions with a ``history`` (the indirect methods).
        labels: Legend labels; default the solvers' names.
        reference: An optimal cost (e.g. the direct method's) to plot Q* − reference instead.
    """
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for s, lab in zip(sols, labels or [s.label for s in sols], strict=True):
        if "cost" not in s.history:
            continue
        it = np.arange(len(s.history["cost"]))
        q = s.history["cost"] - (reference if reference is not None else 0.0)
        a1.plot(it + 1, np.maximum(q, 1e-16), label=lab)
        a2.plot(it + 1, s.history["T_c"], label=lab)
    a1.set(
        xscale="log",
        yscale="log",
        xlabel="iteration + 1",
        ylabel="Q* − Q*_direct" if reference is not None else "Q*",
        title="cost",
    )
    a2.set(xscale="log", yscale="log", xlabel="iteration + 1", ylabel="T_c (eq. 31)", title="stationarity")
    for a in (a1, a2):
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize="small")
    return fig


def plot_overlay(a: Solution, b: Solution, labels: Sequence[str] | None = None) -> Figure:
    """Joint angles of two solutions on the same axes, and their difference [rad].

    The joint limits are dashed lines, each solution's over-limit stretches red (as in
    :func:`plot_joint_angles`), and the title gives both verdicts."""
    pb = problem_of(a)
    la, lb = labels or (a.label, b.label)
    fig, axs = plt.subplots(
        pb.n + 1, 1, figsize=(7, 1.5 * (pb.n + 1) + 0.6), sharex=True, constrained_layout=True
    )
    units = joint_units(pb.robot, pb.n)
    marks = [_marks.marks_of(a), _marks.marks_of(b)]
    for i in range(pb.n):
        axs[i].plot(a.t, a.theta[:, i], lw=2.5, alpha=0.6, label=la)
        axs[i].plot(b.t, b.theta[:, i], "--", color="k", lw=1, label=lb)
        limit_lines(axs[i], pb, i)
        for mk in marks:
            if mk is not None:
                fault_stretches(axs[i], mk, mk.where(("joint_limits",), joint=i), mk.theta.T)
        axs[i].set_ylabel(f"{pb.robot.joint_names[i]} [{units[i]}]")
        axs[i].grid(alpha=0.3)
    legend_outside(axs[0])
    axs[0].set_title(f"{la}: {headline(marks[0])}\n{lb}: {headline(marks[1])}", fontsize="medium")
    axs[-1].semilogy(a.t, np.abs(a.theta - b.theta).max(axis=1) + 1e-17)
    axs[-1].set_ylabel("max |Δθ| [rad]")
    axs[-1].set_xlabel("t [s]")
    axs[-1].grid(alpha=0.3, which="both")
    return fig


def plot_solution(sol: Solution) -> Figure:
    """The arm snapshots, the joint angles and the joint rates of one solution in one figure.

    The arm is on the left (in 3-D axes for a spatial robot, see :func:`plot_arm`), one axes
    per joint angle and one for the joint rates on the right.
    """
    pb = problem_of(sol)
    fig = plt.figure(figsize=(16, max(6.5, 1.0 * (pb.n + 1) + 1.5)), constrained_layout=True)
    gs = fig.add_gridspec(pb.n + 1, 2, width_ratios=[1.3, 1], height_ratios=[1] * pb.n + [2])
    plot_arm(sol, ax=fig.add_subplot(gs[:, 0], projection="3d" if pb.robot.dim == 3 else None))
    first = fig.add_subplot(gs[0, 1])
    axs = [first] + [fig.add_subplot(gs[i, 1], sharex=first) for i in range(1, pb.n + 1)]
    plot_joint_angles(sol, ax=np.array(axs[:-1]))
    plot_joint_rates(sol, ax=axs[-1])
    for a in axs[:-1]:
        a.tick_params(labelbottom=False)
        a.set_xlabel("")
    return fig
