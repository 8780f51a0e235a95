r"""Trajectories for a controller: joint positions, velocities and accelerations at a fixed rate.

A :class:`~redres.Solution` holds the motion at the N + 1 grid nodes only. A controller wants
samples at its own rate (500 Hz, 1 kHz, ...), usually many per control interval. This module
makes them from the model itself, never by interpolating the nodes:

- **positions** q(τ): the state equation θ̇ = g(θ, u(θ, τ), τ) integrated from the interval's
  start node θ_k with the interval's held control u(θ, τ) = Z(θ)ᵀ((1 − s)v_k + s v_{k+1}),
  s = (τ − t_k)/h: ``substeps`` classical RK4 steps of length (τ − t_k)/substeps straight from
  t_k to each sample time τ. With ``substeps`` equal to the problem's (the default), a sample at
  τ = t_{k+1} is exactly the model's ``step`` Function (the node θ_{k+1} to round-off),
  so the samples meet the nodes and the motion is continuous across them. With more substeps
  the samples are a finer integration of the same control, which differs from the model's
  nodes by the model's own integration error (and jumps by it at the nodes). Measured between
  the default samples and 8 substeps at 500 Hz: 1.6e-9 rad at most on the paper's example
  (N = 100, h = 0.01 s, one substep), 5.0e-4 rad on ``panda_problem(N=10)`` (h = 0.2 s, one
  substep) — where that matters, solve with a larger N or ``Problem(substeps=...)``;
- **velocities** q̇(τ) = g(q(τ), u(q(τ), τ), τ) at the sampled pose;
- **accelerations** q̈(τ) = d/dτ g(θ(τ), u(θ(τ), τ), τ) along the motion, by CasADi's forward
  mode: ∂g/∂θ·g + ∂g/∂u·du/dτ + ∂g/∂t, where du/dτ = ∂u/∂θ·g + Z(θ)ᵀ(v_{k+1} − v_k)/h holds both
  the change of the null basis Z(θ) along the motion and the slope of the held control, and
  ∂g/∂t holds the task's acceleration ẍ_d(t). The velocity is continuous at the nodes (the
  control is); the acceleration jumps there, because the slope of v does (by up to 9.8 rad/s²
  on the paper's example, median 0.1 rad/s²): a sample at a node time t_k is the start of
  interval k (right-sided).

Measured on the paper's example (solve_direct, N = 100): the samples at node times equal the
node states θ_k and rates g(θ_k, u_k, t_k) exactly (0.0); inside the intervals, central
differences at 10, 20, 40 kHz of the positions match the velocities to 2.7e-7, 6.7e-8,
1.7e-8 rad/s and of the velocities match the accelerations to 4.9e-6, 1.2e-6, 3.1e-7 rad/s²
with 8 substeps (O(dt²), the differences' own error). With one substep the position
differences level off at 8e-7 rad/s: d/dτ of one RK4 step differs from g by its integration
error.

Samples are at t₀ + j/rate, j = 0, 1, ..., up to t_f inclusive when t_f falls on that grid.
A periodic problem can be written as several cycles: cycle i is the same motion shifted by i
periods. The positions repeat exactly only up to the periodicity error θ(t_f) − θ(t₀): a
sample at a cycle boundary t₀ + i·T (0 < i < cycles) is the next cycle's start θ(t₀), so the
motion jumps there by θ(t₀) − θ(t_f) (8.5e-4 rad on the paper's example solved with
solve_direct; the velocities jump by the corresponding difference of g); with a periodicity
error of 0 the cycles join continuously. The last sample, at t₀ + cycles·T, is θ(t_f).

Units: time [s]; positions [rad] (m for a prismatic joint), velocities [rad/s] (m/s),
accelerations [rad/s²] (m/s²).

Size: a rate and a number of cycles are checked before anything is computed. The estimated
working memory, the number of values (samples × (1 + 3n)) times :data:`BYTES_PER_VALUE` of the
output (sampled arrays, CSV or JSON), must be at most :data:`MAX_TRAJECTORY_BYTES`; a larger
request is refused with the estimate and the largest rate that fits.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple, Protocol

import numpy as np

from .. import _checks
from .._io import atomic_write, check_write_target, write_json
from ..exceptions import FileFormatError, InvalidOptionError
from .measurement import measure_samples
from .verdict import Tolerances, verdict_of

if TYPE_CHECKING:
    from ..model.problem import Problem

__all__ = [
    "JSON_LAYOUTS",
    "NodeMotion",
    "SampledTrajectory",
    "TrajectoryCheck",
    "check",
    "joint_names",
    "joint_units",
    "read_csv",
    "ros_time_from_start",
    "sample",
    "sample_count",
    "sample_times",
    "to_ros_dict",
    "write_csv",
    "write_json_trajectory",
    "write_ros_trajectory",
]


class NodeMotion(Protocol):
    """What sampling reads of a :class:`~redres.Solution` (which has it): the node states, the node
    controls and the problem that integrates between them."""

    @property
    def theta(self) -> np.ndarray: ...
    @property
    def v(self) -> np.ndarray: ...
    @property
    def problem(self) -> Problem | None: ...


#: The ``layout=`` of :meth:`redres.Solution.to_json`: redres's own document, or a ROS
#: ``trajectory_msgs/JointTrajectory``.
JSON_LAYOUTS = ("redres", "ros")
#: Relative tolerance (of the interval length h) within which a sample time counts as a node time.
_SNAP = 1e-9
#: Largest estimated working memory [bytes] of sampling (and writing) a trajectory: 1 GiB.
MAX_TRAJECTORY_BYTES = 2**30
#: Peak memory per value written [bytes], by output: measured on the paper's arm (n = 3) from
#: 10⁵ to 10⁶ samples as 35–46 (sampled arrays), 68 (CSV), 218 (JSON) and, for the ROS layout
#: of JSON (a dict per sample, streamed to the file) 122–133, rounded up.
BYTES_PER_VALUE = {"sample": 48, "csv": 72, "json": 224, "ros": 144}


class SampledTrajectory(NamedTuple):
    """Joint motion at a controller's fixed rate, from :func:`sample` (:meth:`Solution.sample`).

    Attributes:
        t: Sample times [s], shape (K,), t₀ + j/rate.
        q: Joint positions [rad], shape (K, n).
        qd: Joint velocities [rad/s], shape (K, n).
        qdd: Joint accelerations [rad/s²], shape (K, n).
        rate: Samples per second [Hz].
        cycles: How many periods of the motion the samples cover.
        joint_names: One name per joint (:attr:`redres.Robot.joint_names`: the URDF's, else
            ``joint1`` ... ``joint{n}``).
        interval: The control interval k each sample was integrated in, shape (K,) (a sample at
            a node time t_k belongs to interval k; one at t_f to interval N − 1).
        qddd: Joint jerks d³q/dt³ [rad/s³], shape (K, n) (with the first-order hold they jump
            at the nodes, with ``hold="cubic"`` the accelerations do not).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    rate: float
    cycles: int
    joint_names: tuple[str, ...]
    interval: np.ndarray
    qddd: np.ndarray | None = None


class TrajectoryCheck(NamedTuple):
    """The limits checked on a sampled trajectory, from :func:`check` (:meth:`Solution.violations_at`).

    Attributes:
        violations: The largest violation of each constraint group at the samples, with the keys
            of :meth:`redres.Solution.violations` (``joint_limits`` [rad], ``velocity_limits``
            [rad/s], one per obstacle); 0 where satisfied.
        max_violation: The largest of ``violations`` (0 without constraints).
        max_velocity: max |q̇| of each joint over the samples [rad/s], shape (n,).
        max_acceleration: max |q̈| of each joint over the samples [rad/s²], shape (n,).
        tracking_error: max_j |x_d(t_j) − f(q_j)| over the samples [length units; plus rad for
            a pose task] (:attr:`redres.Solution.tracking_error` at the nodes only).
        rate: The sample rate checked [Hz].
        samples: How many samples were checked.
    """

    violations: dict[str, float]
    max_violation: float
    max_velocity: np.ndarray
    max_acceleration: np.ndarray
    tracking_error: float
    rate: float
    samples: int


def joint_names(robot) -> tuple[str, ...] | None:
    """The robot's own joint names, or None if it has none.

    :attr:`Robot.joint_names <redres.Robot.joint_names>` when they are the robot's own
    (:attr:`~redres.Robot.has_joint_names`: the movable joints of the URDF a
    :meth:`~redres.SerialChain.from_urdf` robot was read from), else None (the trajectory's
    names are then the defaults ``joint1`` … ``joint{n}``, its CSV columns ``q1`` … ``qn``).
    """
    return tuple(robot.joint_names) if robot.has_joint_names else None


def joint_units(robot, n: int) -> tuple[str, ...]:
    """The position unit of each joint: ``"m"`` for a prismatic joint of a URDF chain, else ``"rad"``."""
    movable = getattr(getattr(robot, "urdf", None), "movable", None)
    if movable is None or len(movable) != n:
        return ("rad",) * n
    return tuple("m" if getattr(j, "type", "") == "prismatic" else "rad" for j in movable)


def sample_count(problem: Problem, rate: float, cycles: int = 1) -> int:
    """How many samples :func:`sample_times` has (computed without them)."""
    span = cycles * (problem.tf - problem.t0)
    return math.floor(span * rate * (1 + 1e-12) + 1e-9) + 1


def sample_times(problem: Problem, rate: float, cycles: int = 1) -> np.ndarray:
    """The sample times t₀ + j/rate [s], j = 0, 1, ..., up to t₀ + cycles·(t_f − t₀) inclusive."""
    return problem.t0 + np.arange(sample_count(problem, rate, cycles)) / rate


def _local_times(problem: Problem, rate: float, count: int, cycles: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct times into a cycle [s] of samples 0 .. count − 1, and which one each sample has.

    When a period holds a whole number M of samples, sample j is j − iM of cycle i, so the
    cycles repeat the first one exactly (and it is computed once).
    """
    T, j = problem.tf - problem.t0, np.arange(count)
    per = T * rate
    if abs(per - round(per)) <= 1e-9 * max(1.0, per):
        M = max(1, round(per))
        index = j - np.minimum(j // M, cycles - 1) * M
        return np.arange(index.max() + 1) / rate, index
    cycle = np.clip(np.floor(j / rate / T + _SNAP / problem.N), 0, cycles - 1)
    return np.clip(j / rate - cycle * T, 0.0, T), j


def _options(problem: Problem, rate, cycles, substeps, output: str) -> tuple[float, int, int | None]:
    rate = _checks.positive("rate", rate, InvalidOptionError)
    cycles = _checks.integer("cycles", cycles, 1, InvalidOptionError)
    if substeps is not None:
        substeps = _checks.integer("substeps", substeps, 1, InvalidOptionError)
    if cycles > 1 and not problem.closes_positions:
        raise InvalidOptionError(
            f"cycles={cycles} repeats the motion, which needs a periodic problem; this one has "
            f"boundary={problem.boundary!r} (use cycles=1)"
        )
    _check_size(problem, rate, cycles, output)
    return rate, cycles, substeps


def _check_size(problem: Problem, rate: float, cycles: int, output: str) -> None:
    """Refuse a trajectory whose estimated working memory exceeds MAX_TRAJECTORY_BYTES."""
    count, width = sample_count(problem, rate, cycles), 1 + 3 * problem.n
    need = count * width * BYTES_PER_VALUE[output]
    if need <= MAX_TRAJECTORY_BYTES:
        return
    period = problem.tf - problem.t0
    most = MAX_TRAJECTORY_BYTES / (width * BYTES_PER_VALUE[output]) - 1  # samples that fit
    fix = (
        f"use rate <= {most / period:.4g} Hz"
        if cycles == 1
        else f"use cycles <= {max(1, math.floor(most / (rate * period))):,} at {rate:g} Hz, or a lower rate"
    )
    what = {
        "sample": "sampling them",
        "csv": "writing them as CSV",
        "json": "writing them as JSON",
        "ros": "writing them as a ROS JointTrajectory in JSON",
    }[output]
    raise InvalidOptionError(
        f"rate = {rate:g} Hz over {cycles:,} cycle(s) of {period:g} s is {count:,} samples of "
        f"{problem.n} joints; {what} needs about {need / 2**30:,.3g} GiB, more than "
        f"MAX_TRAJECTORY_BYTES = {MAX_TRAJECTORY_BYTES / 2**30:g} GiB: {fix}"
    )


def sample(
    solution: NodeMotion, rate: float = 500.0, cycles: int = 1, substeps: int | None = None
) -> SampledTrajectory:
    """Sample a solution's motion at a fixed rate by integrating the model inside each interval.

    Args:
        solution: A solution with its problem attached.
        rate: Samples per second [Hz], > 0.
        cycles: Periods of the motion to write (> 1 only for a periodic problem); cycle i is
            cycle 0 shifted by i·(t_f − t₀). The joint positions repeat only up to the
            solution's periodicity error (see the module docstring).
        substeps: RK4 steps from the interval's node to each sample; default the problem's,
            which reproduces the model's node states at node times.

    Returns:
        The samples at t₀ + j/rate, j = 0 ... up to t₀ + cycles·(t_f − t₀) inclusive.

    Raises:
        InvalidOptionError: A rate that is not finite and > 0, cycles or substeps not an
            integer >= 1, cycles > 1 for a problem that is not periodic, or more samples than
            :data:`MAX_TRAJECTORY_BYTES` allows (before anything is computed).
        FileFormatError: The solution has no problem attached.
    """
    return _sample(solution, rate, cycles, substeps, "sample")


def _sample(solution: NodeMotion, rate, cycles, substeps, output: str) -> SampledTrajectory:
    """:func:`sample`, its size checked for ``output`` (a key of BYTES_PER_VALUE)."""
    problem = _problem_of(solution)
    rate, cycles, substeps = _options(problem, rate, cycles, substeps, output)
    t = sample_times(problem, rate, cycles)
    local, index = _local_times(problem, rate, t.size, cycles)
    smp = problem.model.sample(
        solution.theta, solution.v, problem.t0 + local, substeps, accelerations=True, jerk=True
    )
    if smp.acceleration is None or smp.jerk is None:
        raise RuntimeError("the model sampled the motion without the accelerations it was asked for")
    q, qd, qdd = smp.theta[index], smp.rate[index], smp.acceleration[index]
    names = problem.robot.joint_names
    return SampledTrajectory(
        t=t,
        q=q,
        qd=qd,
        qdd=qdd,
        rate=rate,
        cycles=cycles,
        joint_names=names,
        interval=smp.interval[index],
        qddd=smp.jerk[index],
    )


def check(solution: NodeMotion, rate: float = 1000.0, substeps: int | None = None) -> TrajectoryCheck:
    """The joint limits, obstacles and joint-rate limits checked on the motion sampled at ``rate``.

    One cycle is checked (further cycles repeat it). The same constraint functions as
    :meth:`redres.Solution.violations` are evaluated, at the samples of :func:`sample` instead of
    ``SAMPLES_PER_INTERVAL`` points per interval; the samples include every node time that
    falls on the rate's grid, so the result is at least the largest violation at those nodes.

    Args:
        solution: A solution with its problem attached.
        rate: Samples per second [Hz], > 0.
        substeps: As in :func:`sample`.
    """
    problem = _problem_of(solution)
    traj = sample(solution, rate, 1, substeps)
    found = verdict_of(problem, measure_samples(problem, traj.t, traj.q, traj.qd), Tolerances())
    K = traj.t.size
    e = np.array(problem.model.task_error.map(K)(traj.q.T, traj.t[None, :])).reshape(-1, K)
    out = found.violations()
    return TrajectoryCheck(
        violations=out,
        max_violation=max(out.values(), default=0.0),
        max_velocity=np.abs(traj.qd).max(axis=0),
        max_acceleration=np.abs(traj.qdd).max(axis=0),
        tracking_error=float(np.linalg.norm(e, axis=0).max()),
        rate=traj.rate,
        samples=K,
    )


def csv_header(names: tuple[str, ...], default: bool) -> list[str]:
    """Column names: ``t``, then positions, velocities, accelerations of each joint.

    ``q1..qn, qd1..qdn, qdd1..qddn`` for a robot without joint names (``default``), else
    ``q_<name>``, ``qd_<name>``, ``qdd_<name>``.
    """
    if default:
        n = len(names)
        return ["t", *(f"{p}{i + 1}" for p in ("q", "qd", "qdd") for i in range(n))]
    return ["t", *(f"{p}_{k}" for p in ("q", "qd", "qdd") for k in names)]


def write_csv(
    path: str | os.PathLike,
    solution: NodeMotion,
    rate: float = 500.0,
    cycles: int = 1,
    substeps: int | None = None,
) -> Path:
    """Write the sampled trajectory as CSV, atomically.

    One header line, then one row per sample: ``t`` [s], the joint positions [rad], velocities
    [rad/s] and accelerations [rad/s²] (m, m/s, m/s² for a prismatic joint). Columns are
    ``q1..qn, qd1..qdn, qdd1..qddn``, or ``q_<joint>, qd_<joint>, qdd_<joint>`` with the robot's
    joint names (a URDF robot). Numbers are written with 17 significant digits (they read
    back exactly). ``numpy.loadtxt(path, delimiter=",", skiprows=1)`` reads it.

    Args:
        path: The file to write.
        solution: A solution with its problem attached.
        rate, cycles, substeps: As in :func:`sample`.

    Returns:
        The path written.
    """
    traj = _sample(solution, rate, cycles, substeps, "csv")
    named = joint_names(_problem_of(solution).robot)
    header = csv_header(named or traj.joint_names, default=named is None)
    data = np.column_stack([traj.t, traj.q, traj.qd, traj.qdd])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in data:
        w.writerow([f"{x:.17g}" for x in row])
    text = buf.getvalue().encode()
    return atomic_write(path, lambda f: f.write(text))


def read_csv(path: str | os.PathLike) -> tuple[list[str], np.ndarray]:
    """The header and the data (K, 1 + 3n) of a file written by :func:`write_csv`.

    Raises:
        FileFormatError: The file is not such a CSV (no ``t`` column first, ragged rows, not numbers).
    """
    try:
        with open(path, newline="") as f:
            rows = list(csv.reader(f))
        header, body = rows[0], rows[1:]
        data = np.array([[float(x) for x in row] for row in body], dtype=float).reshape(len(body), -1)
    except (OSError, IndexError, ValueError) as e:
        raise FileFormatError(f"{path}: not a redres trajectory CSV ({type(e).__name__}: {e})") from e
    if not header or header[0] != "t" or (len(header) - 1) % 3 or (body and data.shape[1] != len(header)):
        raise FileFormatError(f"{path}: not a redres trajectory CSV (header {header[:4]}...)")
    return header, data


def to_dict(solution: NodeMotion, traj: SampledTrajectory) -> dict:
    """The JSON document of :func:`write_json_trajectory` for a sampled trajectory."""
    problem = _problem_of(solution)
    units = joint_units(problem.robot, problem.n)
    return {
        "kind": "redres.Trajectory",
        "joint_names": list(traj.joint_names),
        "units": {
            "t": "s",
            "position": list(units),
            "velocity": [f"{u}/s" for u in units],
            "acceleration": [f"{u}/s^2" for u in units],
        },
        "rate": traj.rate,
        "cycles": traj.cycles,
        "period": problem.tf - problem.t0,
        "periodicity_error": float(np.abs(solution.theta[-1] - solution.theta[0]).max()),
        "t": traj.t,
        "position": traj.q,
        "velocity": traj.qd,
        "acceleration": traj.qdd,
        "problem_fingerprint": problem.fingerprint(),
    }


def write_json_trajectory(
    path: str | os.PathLike,
    solution: NodeMotion,
    rate: float = 500.0,
    cycles: int = 1,
    substeps: int | None = None,
) -> Path:
    """Write the sampled trajectory as JSON, atomically.

    The document has ``joint_names``, ``units`` (``t``: ``"s"``; ``position``, ``velocity``,
    ``acceleration``: one unit per joint, ``"rad"``, ``"rad/s"``, ``"rad/s^2"``, or ``"m"`` ...
    for a prismatic joint), ``rate`` [Hz], ``cycles``, ``period`` [s], ``periodicity_error``
    [rad], ``t`` (K,), ``position``, ``velocity``, ``acceleration`` (K lists of n numbers) and
    ``problem_fingerprint`` (:meth:`redres.Problem.fingerprint`). Floats are written as
    Python's shortest repr (they read back exactly).

    Args:
        path: The file to write.
        solution: A solution with its problem attached.
        rate, cycles, substeps: As in :func:`sample`.

    Returns:
        The path written.
    """
    return write_json(path, to_dict(solution, _sample(solution, rate, cycles, substeps, "json")))


def ros_time_from_start(count: int, rate: float) -> list[dict[str, int]]:
    """The ``builtin_interfaces/Duration`` of samples 0 … count − 1 at ``rate``: j/rate [s].

    ``{"sec": s, "nanosec": ns}`` with 0 <= ns < 10⁹ (the ROS 2 layout). The nanoseconds j·10⁹/rate
    are rounded half up exactly, in integers (the float ``rate`` is the fraction p/q it holds), so
    each is within 0.5 ns of j/rate and they never decrease (they increase for rates up to 1 GHz).
    """
    p, q = float(rate).as_integer_ratio()  # rate = p / q exactly
    out = []
    for j in range(count):
        ns = (2 * j * q * 10**9 + p) // (2 * p)  # round(j q 10⁹ / p), half up
        out.append({"sec": ns // 10**9, "nanosec": ns % 10**9})
    return out


def to_ros_dict(traj: SampledTrajectory) -> dict:
    """A sampled trajectory as the JSON form of a ROS ``trajectory_msgs/JointTrajectory``.

    ``joint_names`` (:attr:`redres.Robot.joint_names`: a URDF robot's own) and ``points``, one
    ``trajectory_msgs/JointTrajectoryPoint`` per sample: ``positions`` [rad, m for a prismatic
    joint], ``velocities``, ``accelerations`` and ``time_from_start`` (ROS 2
    ``builtin_interfaces/Duration``, see :func:`ros_time_from_start`), measured from the
    problem's t₀. ``header`` and ``effort`` are left out (their defaults: stamp 0, "start now";
    no efforts). No ROS package is imported.
    """
    rows = zip(traj.q.tolist(), traj.qd.tolist(), traj.qdd.tolist(), strict=True)
    stamps = ros_time_from_start(traj.t.size, traj.rate)
    return {
        "joint_names": list(traj.joint_names),
        "points": [
            {"positions": q, "velocities": qd, "accelerations": qdd, "time_from_start": d}
            for (q, qd, qdd), d in zip(rows, stamps, strict=True)
        ],
    }


def write_ros_trajectory(
    path: str | os.PathLike,
    solution: NodeMotion,
    rate: float = 500.0,
    cycles: int = 1,
    substeps: int | None = None,
) -> Path:
    """Write the sampled trajectory as a ROS ``trajectory_msgs/JointTrajectory`` in JSON (see
    :func:`to_ros_dict`), atomically; floats as Python's shortest repr (they read back exactly).

    Its size is checked against :data:`MAX_TRAJECTORY_BYTES` as this layout's
    (``BYTES_PER_VALUE["ros"]``: a dict per sample, streamed to the file) before anything is
    sampled, and so is the path (a symbolic link, a FIFO, a device or a folder is refused).

    Args:
        path: The file to write.
        solution: A solution with its problem attached.
        rate, cycles, substeps: As in :func:`sample`.

    Returns:
        The path written.
    """
    doc = to_ros_dict(_sample(solution, rate, cycles, substeps, "ros"))
    check_write_target(path)

    def write(f) -> None:  # streamed: no copy of the document, no string of the whole file
        text = io.TextIOWrapper(f, encoding="utf-8", write_through=True)
        json.dump(doc, text, indent=2)
        text.detach()

    return atomic_write(path, write)


def _problem_of(solution: NodeMotion) -> Problem:
    if solution.problem is None:
        raise FileFormatError(
            "this Solution has no problem attached, which sampling needs (the model integrates the "
            "motion); load it with Solution.load(path, problem)"
        )
    return solution.problem
