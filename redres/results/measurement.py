"""What a verdict judges: the raw measures of a motion at every instant it checks, before any
tolerance (:mod:`redres.results.verdict` judges them).

:func:`measure` samples a motion at its nodes and ``problem.samples_per_interval`` instants of
every interval by the model's one sampler (:mod:`redres.model.symbolic.sampling`) and measures
there, with the Function of :func:`~redres.model.symbolic.sampling.build_measures`, each
obstacle pair's penetration depth, the tracking error and the orientation (or tool-axis) error;
the joint positions and rates come with the samples, the seam's jumps from the end nodes. For a
path from waypoints it measures the same at every waypoint instant (:func:`measure_waypoints`).
:func:`measure_samples` measures given samples (a trajectory's, the mesh check's).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

from ..model.symbolic.sampling import build_measures, locate, verdict_times
from ..model.tasks.path import waypoint_path

if TYPE_CHECKING:
    from ..model.problem import Problem

__all__ = ["Measurement", "WaypointMeasures", "measure", "measure_samples", "measure_waypoints"]


class WaypointMeasures(NamedTuple):
    """The raw measures at the W instants at which a path from waypoints is at a waypoint."""

    waypoint: np.ndarray  # (W,) int: the waypoint (a row of PathTask.waypoints)
    t: np.ndarray  # (W,) its instant [s], increasing
    node: np.ndarray  # (W,) bool: a node t_k
    joint: np.ndarray  # (n, W) θ there, sampled as between the nodes
    position: np.ndarray  # (W,) ‖position error‖ [length units]
    orientation: np.ndarray | None  # (W,) angle [rad] (pose and axis tasks)


class Measurement(NamedTuple):
    """The raw measures at every sample instant (K = N·S + 1 of them), before any tolerance."""

    t: np.ndarray  # (K,)
    node: np.ndarray  # (K,) bool: a node t_k
    joint: np.ndarray  # (n, K) θ
    rate: np.ndarray  # (n, K) g
    depth: np.ndarray  # (n_obstacles, K) penetration depth [length units] (negative: clear)
    position: np.ndarray  # (K,) ‖position error‖
    orientation: np.ndarray | None  # (K,) angle [rad]: of R_d Rᵀ (pose tasks), of the tool axis (axis tasks)
    periodicity: np.ndarray | None  # (n,) |θ_N − θ_0|, a periodic boundary only
    rate_jump: np.ndarray | None = None  # (n,) |θ̇(t_f) − θ̇(t₀)|, boundary="periodic" only
    acceleration: np.ndarray | None = None  # (n, K) q̈, with acceleration limits only
    waypoints: WaypointMeasures | None = None  # a path from waypoints only


def measure(problem: Problem, theta, v) -> Measurement:
    """The raw measures of a motion at its nodes and ``problem.samples_per_interval`` instants of every
    interval: the model's sampler, then :func:`measure_samples`; for a path from waypoints also at
    the waypoint instants (:func:`measure_waypoints`)."""
    theta = np.asarray(theta, float)
    limited = problem.acceleration_limits is not None
    smp = problem.model.sample(
        theta, v, verdict_times(problem.t, problem.samples_per_interval), accelerations=limited
    )
    m = measure_samples(problem, smp.t, smp.theta, smp.rate, smp.acceleration)
    if problem.closes_positions:
        m = m._replace(periodicity=np.abs(theta[-1] - theta[0]))
    if problem.closes_rates:
        m = m._replace(rate_jump=np.abs(m.rate[:, -1] - m.rate[:, 0]))
    return m._replace(waypoints=measure_waypoints(problem, theta, v))


def measure_waypoints(problem: Problem, theta, v) -> WaypointMeasures | None:
    """The raw measures of a motion at the instants at which its path is at a waypoint.

    The motion there is the model's sampler's (integrated from the interval's start node with its
    held control, as between the nodes), measured by the verdict's own measures.

    Args:
        problem: The problem.
        theta: Node states θ(t_k) [rad], shape (N+1, n).
        v: Node controls in null-space coordinates, shape (N+1, n − m).

    Returns:
        The :class:`WaypointMeasures`, or None when the task is not a path from waypoints
        (:func:`~redres.model.tasks.path.waypoint_path`) or no waypoint falls in [t₀, t_f].
    """
    path = waypoint_path(problem.task)
    if path is None:
        return None
    index, tw = path.waypoint_instants(problem.t0, problem.tf)
    if tw.size == 0:
        return None
    smp = problem.model.sample(np.asarray(theta, float), v, tw)
    measures = _measures(problem)
    _, position, orientation = (np.array(a, float) for a in measures.map(tw.size)(smp.theta.T, tw[None, :]))
    _, tau = locate(problem.t, tw)
    pose = problem.task.has_orientation or problem.task.has_axis
    return WaypointMeasures(
        waypoint=index,
        t=tw,
        node=(tau == 0.0) | (tau == problem.h),
        joint=smp.theta.T,
        position=position.ravel(),
        orientation=orientation.ravel() if pose else None,
    )


def measure_samples(problem: Problem, t, q, qd, qdd=None) -> Measurement:
    """The raw measures (:func:`~redres.model.symbolic.sampling.build_measures`) at samples of a motion.

    Args:
        problem: The problem.
        t: Sample times [s], shape (K,).
        q: Joint positions there [rad], shape (K, n).
        qd: Joint velocities there [rad/s], shape (K, n).
        qdd: Joint accelerations there [rad/s²], shape (K, n), or None.

    Returns:
        The :class:`Measurement` (``periodicity`` None: it is not a property of samples).
    """
    t = np.asarray(t, float)
    measures = _measures(problem)
    depth, position, orientation = (np.array(a, float) for a in measures.map(t.size)(q.T, t[None, :]))
    _, tau = locate(problem.t, t)
    return Measurement(
        t=t,
        node=(tau == 0.0) | (tau == problem.h),
        joint=np.asarray(q, float).T,
        rate=np.asarray(qd, float).T,
        depth=depth.reshape(sum(len(p) for p in problem.obstacle_pairs), t.size),
        position=position.ravel(),
        orientation=orientation.ravel() if problem.task.has_orientation or problem.task.has_axis else None,
        periodicity=None,
        acceleration=None if qdd is None else np.asarray(qdd, float).T,
    )


def _measures(problem: Problem) -> ca.Function:
    """The problem's measures Function at one sample, built once and kept with its model (its
    compiled copy where the cache holds one: the verdict evaluates it on numbers only)."""
    return problem.model.numeric(("verdict_measures",), lambda: build_measures(problem))
