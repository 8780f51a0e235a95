r"""The one sampler of a motion between its nodes, and the measures taken on the samples.

A motion is known at its N + 1 nodes (θ_k, the node controls v_k). Between them it is what the
model integrates: on interval k, from θ_k, with the held control
u(θ, τ) = Z(θ)ᵀ((1 − s)v_k + s v_{k+1}), s = (τ − t_k)/h. Everything that looks between the nodes
— the verdict, the hard constraints of the direct method, the trajectories for a controller, the
plots — samples the motion through :func:`build_sampler` (``Model.sampler``, ``Model.sample``):

- **positions** q(t_k + τ): ``steps`` classical RK4 steps of length τ/steps straight from θ_k. With
  the model's own ``substeps`` a sample at τ = h is the model's ``step`` (the node θ_{k+1} to
  round-off), so the samples meet the nodes;
- **velocities** q̇ = g(q, u(q, τ), τ) at the sampled pose;
- **accelerations** (optional) q̈ = d/dτ g(θ(τ), u(θ(τ), τ), τ) along the motion, by CasADi's
  forward mode: ∂g/∂θ·g + ∂g/∂u·du/dτ + ∂g/∂t (the change of the null basis along the motion, the
  slope of the held control and the task's acceleration).

A sample at a node time t_k belongs to interval k (right-sided); one at t_f to interval N − 1 at
τ = h. :func:`locate` finds the interval and the time into it of any time in [t₀, t_f].

:func:`build_measures` makes the Function of what the verdict measures at one sample (θ, t): each
obstacle pair's penetration depth [length units], the
position error [length units] and, for a pose task, the orientation error angle [rad] (for an
axis task the angle between the tool axis and its direction [rad]).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

from ..tasks.kinematics import axial, oriented
from ..tasks.rotations import vee

if TYPE_CHECKING:
    from .protocols import ModelFunctions, ProblemFields

__all__ = [
    "SAMPLES_PER_INTERVAL",
    "SAMPLES_WITH_ACCELERATIONS",
    "SNAP",
    "Samples",
    "build_measures",
    "build_sampler",
    "locate",
    "rk4",
    "verdict_times",
]

#: Sample instants per control interval at which the verdict measures a motion (and the hard
#: constraints of the direct method are imposed).
SAMPLES_PER_INTERVAL = 10
#: The same with acceleration limits: the accelerations of a held control change faster between
#: the nodes (a motion held to its limit at 10 instants per interval exceeded it by 6.8e-3 rad/s²
#: between them, at 40 by less than the verdict's 1e-3).
SAMPLES_WITH_ACCELERATIONS = 40
#: Relative tolerance (of the interval length h) within which a sample time counts as a node time.
SNAP = 1e-9


class Samples(NamedTuple):
    """A motion sampled between its nodes, from :meth:`Model.sample <redres.Model.sample>`.

    Attributes:
        t: Sample times [s], shape (K,).
        interval: The control interval k each sample was integrated in, shape (K,).
        theta: Joint positions q(t) [rad], shape (K, n).
        rate: Joint velocities q̇(t) [rad/s], shape (K, n).
        acceleration: Joint accelerations q̈(t) [rad/s²], shape (K, n), or None when not asked for.
        jerk: Joint jerks d³q/dt³ [rad/s³], shape (K, n), or None when not asked for.
    """

    t: np.ndarray
    interval: np.ndarray
    theta: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray | None
    jerk: np.ndarray | None = None


def rk4(rhs: Callable, z, t, h, steps: int):
    """Classical RK4 of ż = rhs(z, t) with ``steps`` equal substeps over h (h < 0: backward)."""
    dt = h / steps
    for j in range(steps):
        tj = t + j * dt
        k1 = rhs(z, tj)
        k2 = rhs(z + dt / 2 * k1, tj + dt / 2)
        k3 = rhs(z + dt / 2 * k2, tj + dt / 2)
        k4 = rhs(z + dt * k3, tj + dt)
        z = z + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z


def build_sampler(model: ModelFunctions, steps: int, accelerations: bool, jerk: bool = False) -> ca.Function:
    r"""The Function that samples one control interval (see the module docstring).

    Inputs ``theta`` (θ_k, (n,)), the interval's control inputs (``v``, ``v_next`` for the
    first-order hold, with ``v_prev`` and ``v_after`` for the cubic one, each (n − m,),
    :mod:`redres.model.symbolic.hold`),
    ``t`` (t_k [s]) and ``tau`` (the time into the interval [s], 0 <= τ <= h); outputs ``q`` and
    ``qd`` (n,) at t_k + τ, ``qdd`` (n,) with ``accelerations`` and ``qddd`` (n,), the jerk, with
    ``jerk`` as well.
    """
    n, r, h = model.n, model.redundancy, model.h
    th, z = ca.SX.sym("theta", n), ca.SX.sym("z", n)
    held = model.hold.symbols(r)
    tk, tau, t = ca.SX.sym("t"), ca.SX.sym("tau"), ca.SX.sym("time")
    g = model.joint_rate(z, model.control(z, *held, (t - tk) / h), t)
    outs = [g]
    along = ca.vertcat(z, t), ca.vertcat(g, 1)  # d/dτ along θ̇ = g: directional in (θ, t) along (g, 1)
    if accelerations:
        outs.append(ca.jtimes(g, *along))
    if accelerations and jerk:
        outs.append(ca.jtimes(outs[-1], *along))
    flow = ca.Function("flow", [z, t, *held, tk], outs)
    q = rk4(lambda z_, t_: flow.call([z_, t_, *held, tk])[0], th, tk, tau, steps)
    at = flow.call([q, tk + tau, *held, tk])
    return ca.Function(
        "sample_interval",
        [th, *held, tk, tau],
        [q, *at],
        ["theta", *model.hold.names, "t", "tau"],
        ["q", "qd", *(["qdd"] if accelerations else []), *(["qddd"] if accelerations and jerk else [])],
    )


def locate(t_nodes: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The interval k and the time τ into it [s] of each time in [t₀, t_f].

    A time within :data:`SNAP`·h of a node t_k is that node's (τ = 0, or τ = h at t_f).

    Args:
        t_nodes: The grid t₀ … t_f, shape (N+1,).
        times: Times [s], shape (K,), within [t₀, t_f].

    Returns:
        ``(k, tau)``, shapes (K,) and (K,).
    """
    N = t_nodes.size - 1
    h = (t_nodes[-1] - t_nodes[0]) / N
    local = np.asarray(times, float) - t_nodes[0]
    k = np.clip(np.floor(local / h + SNAP), 0, N - 1).astype(int)
    tau = np.clip(local - (t_nodes[k] - t_nodes[0]), 0.0, h)
    tau[tau < SNAP * h] = 0.0
    tau[tau > (1 - SNAP) * h] = h
    return k, tau


def verdict_times(t_nodes: np.ndarray, per_interval: int = SAMPLES_PER_INTERVAL) -> np.ndarray:
    """The instants the verdict measures: ``per_interval`` equally spaced ones in every interval
    (its start node first) and t_f, shape (N·S + 1,)."""
    h = (t_nodes[-1] - t_nodes[0]) / (t_nodes.size - 1)
    inside = t_nodes[:-1, None] + np.arange(per_interval)[None, :] * (h / per_interval)
    return np.concatenate([inside.ravel(), t_nodes[-1:]])


def build_measures(problem: ProblemFields) -> ca.Function:
    """What the verdict measures at one sample, as one Function of (θ (n,), t).

    Outputs ``depth`` (the penetration of each obstacle pair, in the order of
    ``problem.obstacle_pairs`` [length units]),
    ``position`` (‖position error‖ [length units]) and ``orientation`` (the angle of R_d Rᵀ [rad],
    for an axis task the angle between the tool axis R(θ)a and d(t) [rad]; 0 for a task without
    either).
    """
    th, t = ca.SX.sym("theta", problem.n), ca.SX.sym("t")
    depths = [ob.penetration(problem.robot, th, problem.capsules) for ob in problem.obstacles]
    depth = ca.vertcat(*depths) if depths else ca.SX(0, 1)
    err = problem.kinematics.error(th, t)
    task = problem.task
    pose = task.has_orientation or task.has_axis
    position = ca.norm_2(err[:3] if pose else err)
    if oriented(task):
        S = task.rotation(t) @ problem.robot.rotation(th).T
        orientation = ca.atan2(ca.norm_2(vee(S - S.T)) / 2, (ca.trace(S) - 1) / 2)
    elif axial(task):
        a, d = problem.robot.rotation(th) @ ca.DM(task.axis), task.direction(t)
        orientation = ca.atan2(ca.norm_2(ca.cross(a, d)), ca.dot(a, d))
    else:
        orientation = ca.SX(0)
    return ca.Function(
        "measures",
        [th, t],
        [depth, position, orientation],
        ["theta", "t"],
        ["depth", "position", "orientation"],
    )
