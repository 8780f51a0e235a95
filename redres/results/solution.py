"""The one result type that every solver returns, and its ``.npz`` file format."""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import _checks
from .._io import atomic_write, jsonable
from ..exceptions import (
    FileFormatError,
    InvalidOptionError,
    InvalidProblemError,
    SingularityError,
    SingularityWarning,
)
from ..model.kinematics import basis_conditioning, best_directions
from . import solution_file, trajectory
from .solution_file import FILE_KIND, FILE_VERSION
from .verdict import Tolerances, Verdict, measure, verdict_of

if TYPE_CHECKING:
    from ..model.problem import Problem

__all__ = ["STATUSES", "Solution", "ipopt_status"]

#: A Solution warns where σ_min(P E) of its null-space directions falls below this at a node
#: (n − m >= 2; over 300 poses of the Panda's Γ(x(t₀)) it stayed above 0.021).
BASIS_THRESHOLD = 1e-3
#: How the SingularityWarning of :func:`warn_degenerate_basis` starts (a search ignores it for its starts).
DEGENERATE_BASIS = "the null-space coordinates degenerate"

#: The status words of every solver, with what they mean. The solver's own word (IPOPT's
#: ``return_status``, ...) is kept beside it in :attr:`Solution.solver_status`.
STATUSES = {
    "converged": "the solver met its convergence test",
    "acceptable": "the solver stopped at its looser 'acceptable' tolerance",
    "max_iter": "the iteration limit was reached first",
    "diverged": "the cost grew without bound (best iterate returned)",
    "stalled": "the line search found no decrease",
    "infeasible": "the solver found the constraints infeasible",
    "interrupted": "the solve was interrupted (Ctrl-C)",
    "failed": "the solver failed for another reason (see solver_status and message)",
}

_IPOPT = {
    "Solve_Succeeded": ("converged", "IPOPT converged to the requested tolerance"),
    "Solved_To_Acceptable_Level": ("acceptable", "IPOPT stopped at its looser acceptable tolerance"),
    "Maximum_Iterations_Exceeded": ("max_iter", "IPOPT did not converge: it reached its iteration limit"),
    "Maximum_CpuTime_Exceeded": ("max_iter", "IPOPT did not converge: it reached its CPU time limit"),
    "Maximum_WallTime_Exceeded": ("max_iter", "IPOPT did not converge: it reached its wall time limit"),
    "Infeasible_Problem_Detected": (
        "infeasible",
        "IPOPT did not converge: it found the constraints locally infeasible",
    ),
    "Diverging_Iterates": ("diverged", "IPOPT did not converge: its iterates diverged"),
    "Search_Direction_Becomes_Too_Small": (
        "stalled",
        "IPOPT did not converge: its search direction became too small",
    ),
    "User_Requested_Stop": ("interrupted", "the solve was stopped"),
}


def ipopt_status(raw: str) -> tuple[str, str]:
    """``(status, message)`` of an IPOPT ``return_status`` in the vocabulary of :data:`STATUSES`."""
    return _IPOPT.get(raw, ("failed", f"IPOPT did not converge: {raw}"))


@dataclass(eq=False)
class Solution:
    """A joint motion on the problem's grid, with its cost and how it was found.

    Attributes:
        t: Grid times [s], shape (N+1,).
        theta: Joint angles θ(t_k) [rad], shape (N+1, n).
        penalty_state: The penalty state θ_{n+1}(t_k), shape (N+1,) (alias ``theta_e``).
        u: The joint-space controls at the nodes, u_k = Z(θ_k)ᵀv_k [rad/s], shape (N+1, n), each
            in the null space of J(θ_k); between nodes the motion uses the first-order hold of v.
        v: The node controls in null-space coordinates (what the solvers optimize), (N+1, n − m).
        cost: Q* of eq. (14), evaluated by the model for this motion (whatever the solver
            minimized, so that costs of different solvers compare).
        cost_terms: The parts of Q*: ``velocity`` (∫½gᵀWg), ``pose`` (k_h∫p),
            ``velocity_limit`` (∫ rate penalty), ``state_penalty`` (eq. 28), ``periodic`` (eq. 25).
        converged: Whether the solver met its own convergence test (see :attr:`success` for
            whether the motion is also right).
        status: How the solve ended, a word of :data:`STATUSES` (``converged``, ``max_iter``, ...).
        message: A sentence about how the solve ended.
        solver: The name of the solver that made it (``"direct"``, ``"indirect"``: the registered
            names of :mod:`redres.solvers`).
        solver_status: The solver's own status (e.g. IPOPT's ``Solve_Succeeded``).
        iterations: Iterations of the solver.
        solve_time: Wall time of the solve [s], without the model build.
        build_time: Wall time spent building what the solve needed [s].
        psi: Costates ψ(t_k), shape (N+1, n), where the solver has them, else None.
        penalty_costate: The costate ψ_{n+1} (constant, eq. 20), where the solver has it
            (alias ``psi_e``).
        history: Per-iteration arrays (``cost``, ``T_c``, ``step``...) for iterative solvers.
        extras: Raw solver data (IPOPT statistics, objective, options).
        problem: The problem solved (None for a loaded file without one).
        tolerances: The :class:`~redres.Tolerances` that :attr:`verdict` judges by (set per
            solve with ``tolerances=``; assign another to re-judge).
        method: How the solver ran: ``"penalty"``, ``"hard"`` (with ``":free-pose"`` for a free
            initial pose) for the direct solver, ``"paper"``, ``"armijo"``, ``"lbfgs"`` for the
            indirect one.
    """

    t: np.ndarray
    theta: np.ndarray
    penalty_state: np.ndarray
    u: np.ndarray
    v: np.ndarray
    cost: float
    cost_terms: dict[str, float]
    converged: bool
    status: str
    message: str
    solver: str
    solver_status: str = ""
    iterations: int = 0
    solve_time: float = 0.0
    build_time: float = 0.0
    psi: np.ndarray | None = None
    penalty_costate: float | None = None
    history: dict[str, np.ndarray] = field(default_factory=dict)
    extras: dict[str, Any] = field(default_factory=dict)
    problem: Problem | None = field(default=None, repr=False)
    tolerances: Tolerances = field(default_factory=Tolerances, repr=False)
    method: str = ""

    @property
    def label(self) -> str:
        """``"<solver>:<method>"`` (e.g. ``"direct:penalty"``, ``"indirect:lbfgs"``), for tables and plots."""
        return f"{self.solver}:{self.method}" if self.method else self.solver

    @classmethod
    def from_controls(cls, problem: Problem, v, theta0=None, **info) -> Solution:
        """Integrate the controls from θ(t₀) with the problem's model and fill in the cost.

        Args:
            problem: The problem.
            v: Node controls in null-space coordinates, shape (N+1, n − m).
            theta0: Initial pose [rad], shape (n,); default ``problem.theta0``.
            **info: The other fields (``converged``, ``status``, ``message``, ``solver``, ...).
        """
        th0 = problem.start_pose() if theta0 is None else np.asarray(theta0, float)
        model = problem.model
        v = np.array(v, dtype=float).reshape(problem.N + 1, model.redundancy)
        Q, terms, traj = model.cost(th0, v)
        _check_singular(problem, traj.theta, Q, v)
        return cls(
            t=problem.t,
            theta=traj.theta,
            penalty_state=traj.penalty_state,
            u=model.joint_controls(traj.theta, v),
            v=v,
            cost=Q,
            cost_terms=terms,
            problem=problem,
            **info,
        )

    # -- derived quantities ----------------------------------------------------------------
    @property
    def success(self) -> bool:
        """Whether the motion is right: the solver ``converged`` **and** the motion is :attr:`feasible`.

        Raises:
            FileFormatError: No problem is attached (the verdict needs it).
        """
        return bool(self.converged) and self.feasible

    @property
    def feasible(self) -> bool:
        """Whether every check of :attr:`verdict` passed (limits, obstacles, rates, tracking, cycle)."""
        return self.verdict.feasible

    @property
    def verdict(self) -> Verdict:
        """The :class:`~redres.Verdict` on this motion at :attr:`tolerances`.

        Every check (joint limits [rad], obstacle penetration depth [length units], joint rates
        [rad/s], tracking [length units] and orientation [rad], periodicity [rad]) is measured
        at the nodes and at the sample instants between them (:mod:`redres.verdict`); the
        measurement is made once per solution, the verdict once per set of tolerances.
        ``str(solution.verdict)`` is a readable report.

        Raises:
            FileFormatError: No problem is attached.
        """
        tol = Tolerances.of(self.tolerances)
        cache = self.__dict__.setdefault("_verdicts", {})
        if tol not in cache:
            cache[tol] = verdict_of(self._problem(), self._measurement, tol)
        return cache[tol]

    def check(self, tolerances: Tolerances | dict | None = None) -> Verdict:
        """The verdict at other tolerances (a :class:`~redres.Tolerances` or a dict of some), without
        changing :attr:`tolerances`."""
        return verdict_of(self._problem(), self._measurement, Tolerances.of(tolerances))

    @cached_property
    def _measurement(self):
        return measure(self._problem(), self.theta, self.v)

    def _success_or_none(self) -> bool | None:
        """:attr:`success`, or None when no problem is attached to judge the motion."""
        return None if self.problem is None else self.success

    @property
    def theta_e(self) -> np.ndarray:
        """Alias of :attr:`penalty_state` (the paper's θ_{n+1})."""
        return self.penalty_state

    @property
    def psi_e(self) -> float | None:
        """Alias of :attr:`penalty_costate` (the paper's ψ_{n+1})."""
        return self.penalty_costate

    @property
    def theta_dot(self) -> np.ndarray:
        """Joint rates g(θ_k, u_k, t_k) [rad/s] at the nodes, shape (N+1, n)."""
        model = self._model()
        return np.array(model.joint_rate.map(self.t.size)(self.theta.T, self.u.T, self.t[None, :])).T

    @property
    def periodicity_error(self) -> float:
        """max |θ(t_f) − θ(t₀)| [rad]."""
        return float(np.abs(self.theta[-1] - self.theta[0]).max())

    @property
    def tracking_error(self) -> float:
        """max_k |x(t_k) − f(θ_k)| over the nodes [length units; plus rad for a pose task]."""
        pb = self._problem()
        e = np.array(pb.model.task_error.map(self.t.size)(self.theta.T, self.t[None, :]))
        return float(np.linalg.norm(e, axis=0).max())

    def violations(self) -> dict[str, float]:
        """Largest violation of each constraint group, at the nodes and between them: the values of
        the verdict's constraint checks (:meth:`Verdict.violations <redres.Verdict.violations>`).

        Returns:
            ``{"joint_limits": [rad], <obstacle name>: penetration [length units],
            "velocity_limits": [rad/s]}`` (the groups the problem has), 0 where satisfied.
        """
        return self.verdict.violations()

    @property
    def max_violation(self) -> float:
        """The largest of :meth:`violations` (0 if there are no constraints)."""
        return max(self.violations().values(), default=0.0)

    def _problem(self) -> Problem:
        if self.problem is None:
            raise FileFormatError(
                "this Solution has no problem attached; load it with Solution.load(path, problem)"
            )
        return self.problem

    def _model(self):
        return self._problem().model

    def summary(self) -> dict[str, Any]:
        """A JSON-able dict of the headline numbers: ``success``, ``converged`` and ``feasible``
        (None without a problem), the costs, and with a problem the errors, violations,
        ``tolerances`` and ``verdict`` (:meth:`Verdict.summary <redres.Verdict.summary>`)."""
        out: dict[str, Any] = {
            "solver": self.solver,
            "method": self.method,
            "success": self._success_or_none(),
            "converged": bool(self.converged),
            "feasible": None if self.problem is None else self.feasible,
            "status": self.status,
            "solver_status": self.solver_status,
            "cost": float(self.cost),
            "cost_terms": {k: float(v) for k, v in self.cost_terms.items()},
            "iterations": int(self.iterations),
            "solve_time": float(self.solve_time),
            "build_time": float(self.build_time),
        }
        if self.problem is not None:
            out |= {
                "periodicity_error": self.periodicity_error,
                "tracking_error": self.tracking_error,
                "violations": self.violations(),
                "tolerances": _json_tolerances(self.tolerances),
                "verdict": self.verdict.summary(),
            }
        return out

    def __repr__(self) -> str:
        if self.problem is None:
            judged = "success=? (no problem attached)"
        else:
            failed = [c.name for c in self.verdict.failed]
            judged = f"success={self.success}, feasible={not failed}" + (
                f" (failed: {', '.join(failed)})" if failed else ""
            )
        return (
            f"Solution(solver={self.label!r}, {judged}, converged={self.converged}, "
            f"status={self.status!r}, cost={self.cost:.6g}, iterations={self.iterations}, "
            f"solve_time={self.solve_time:.3g}s)"
        )

    # -- files -------------------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write the solution to an ``.npz`` file, atomically (no pickle).

        The file is written beside the target and renamed over it, so an interrupted save
        leaves any previous file intact.

        Returns:
            The path written.
        """
        meta = {
            "kind": FILE_KIND,
            "version": FILE_VERSION,
            "cost": float(self.cost),
            "cost_terms": self.cost_terms,
            "success": self._success_or_none(),
            "converged": bool(self.converged),
            "tolerances": _json_tolerances(self.tolerances),
            "status": self.status,
            "solver_status": self.solver_status,
            "message": self.message,
            "solver": self.solver,
            "method": self.method,
            "iterations": int(self.iterations),
            "solve_time": float(self.solve_time),
            "build_time": float(self.build_time),
            "psi_e": None if self.penalty_costate is None else float(self.penalty_costate),
            "history_keys": sorted(self.history),
            "extras": jsonable(self.extras),
            "problem": None if self.problem is None else self.problem.describe(),
            "problem_fingerprint": None if self.problem is None else self.problem.fingerprint(),
        }
        arrays = {"t": self.t, "theta": self.theta, "theta_e": self.penalty_state, "u": self.u, "v": self.v}
        if self.psi is not None:
            arrays["psi"] = self.psi
        arrays |= {f"history.{k}": np.asarray(v) for k, v in self.history.items()}
        arrays["meta"] = np.array(json.dumps(meta))
        return atomic_write(path, lambda f: np.savez(f, allow_pickle=True, **arrays))

    @classmethod
    def load(cls, path: str | os.PathLike, problem: Problem | None = None) -> Solution:
        """Read a file written by :meth:`save`.

        Args:
            path: The ``.npz`` file.
            problem: The problem it solves, to attach (needed for violations and plots). A file
                saved with a problem loads only with a problem of the same
                :meth:`~redres.Problem.fingerprint` (θ(t₀) aside); a file saved without one
                loads with any problem whose grid and array shapes it fits.

        With a problem, the stored controls are integrated again from the stored θ(t₀) by the
        problem's model: a file whose nodes, joint controls or cost are not what they give
        (beyond :data:`~redres.results.solution_file.STATE_TOLERANCE` and
        :data:`~redres.results.solution_file.COST_TOLERANCE`) is refused, so that the verdict
        judges the motion the controls make. Without a problem the stored numbers are kept as
        they are and ``success`` is unknown (None in :meth:`summary`). Every size is checked
        before anything is decompressed (:mod:`redres.results.solution_file`).

        Raises:
            FileFormatError: The file is not a redres Solution of a version this code reads
                (truncated, not a zip, too large, a bad metadata field, missing arrays), it does
                not fit ``problem``, or its stored motion or cost is not what its controls give
                (the message names what differs, file value first).
            FileAccessError: The file does not exist or cannot be read.
        """
        data, meta = solution_file.read(path, problem)
        history = {k: data.pop(f"history.{k}") for k in meta["history_keys"]}
        # files written before Solution.method held "<solver>:<method>" in "solver"
        solver, _, method = str(meta["solver"]).partition(":")
        method = str(meta.get("method", method))
        return cls(
            t=data["t"],
            theta=data["theta"],
            penalty_state=data["theta_e"],
            u=data["u"],
            v=data["v"],
            psi=data.get("psi"),
            cost=meta["cost"],
            cost_terms=meta["cost_terms"],
            converged=meta.get("converged", meta["success"]),
            status=meta["status"],
            solver_status=meta.get("solver_status", ""),
            message=meta["message"],
            solver=solver,
            method=method,
            iterations=meta["iterations"],
            solve_time=meta["solve_time"],
            build_time=meta["build_time"],
            penalty_costate=meta["psi_e"],
            history=history,
            extras=meta["extras"],
            problem=problem,
        )

    # -- trajectories out (redres.trajectory) -------------------------------------------------
    def sample(
        self, rate: float = 500.0, cycles: int = 1, substeps: int | None = None
    ) -> trajectory.SampledTrajectory:
        """Times, joint positions, velocities and accelerations at a controller's fixed rate.

        The model is integrated inside each interval from its node with the interval's held
        control (RK4), not interpolated between nodes; see :mod:`redres.trajectory`.

        Args:
            rate: Samples per second [Hz].
            cycles: Periods to write (> 1 only for a periodic problem); the positions repeat
                only up to :attr:`periodicity_error`.
            substeps: RK4 steps from the node to each sample; default the problem's (the
                samples at node times are then the nodes :attr:`theta` exactly).

        Returns:
            A :class:`redres.trajectory.SampledTrajectory`: ``t`` (K,) [s], ``q``, ``qd``,
            ``qdd`` (K, n) [rad, rad/s, rad/s²].

        Raises:
            InvalidOptionError: A bad rate, cycles or substeps (or cycles > 1, not periodic).
            FileFormatError: No problem is attached.
        """
        return trajectory.sample(self, rate, cycles, substeps)

    def to_csv(
        self, path: str | os.PathLike, rate: float = 500.0, cycles: int = 1, substeps: int | None = None
    ) -> Path:
        """Write :meth:`sample` as CSV, atomically: a header line, then ``t`` [s], positions [rad],
        velocities [rad/s], accelerations [rad/s²] per row (see :func:`redres.trajectory.write_csv`).

        Returns:
            The path written.
        """
        return trajectory.write_csv(path, self, rate, cycles, substeps)

    def to_json(
        self,
        path: str | os.PathLike,
        rate: float = 500.0,
        cycles: int = 1,
        substeps: int | None = None,
        layout: str = "redres",
    ) -> Path:
        """Write :meth:`sample` as JSON, atomically.

        Args:
            path: The file to write.
            rate, cycles, substeps: As in :meth:`sample`.
            layout: ``"redres"``: ``joint_names``, ``units``, ``rate``, ``t``, ``position``,
                ``velocity``, ``acceleration`` and ``problem_fingerprint`` (see
                :func:`redres.trajectory.write_json_trajectory`). ``"ros"``: a ROS
                ``trajectory_msgs/JointTrajectory`` — ``joint_names`` and ``points`` with
                ``positions``, ``velocities``, ``accelerations`` and ``time_from_start``
                ``{"sec", "nanosec"}`` (ROS 2 ``builtin_interfaces/Duration``; see
                :func:`redres.trajectory.to_ros_dict`), without importing ROS.

        Returns:
            The path written.

        Raises:
            InvalidOptionError: An unknown layout (before any work).
        """
        layout = _checks.choice("layout", layout, trajectory.JSON_LAYOUTS, InvalidOptionError)
        if layout == "ros":
            return trajectory.write_ros_trajectory(path, self, rate, cycles, substeps)
        return trajectory.write_json_trajectory(path, self, rate, cycles, substeps)

    def violations_at(self, rate: float = 1000.0, substeps: int | None = None) -> trajectory.TrajectoryCheck:
        """The limits checked on the motion sampled at ``rate`` (what a controller at that rate sees).

        Args:
            rate: Samples per second [Hz].
            substeps: As in :meth:`sample`.

        Returns:
            A :class:`redres.trajectory.TrajectoryCheck`: ``violations`` (the keys of
            :meth:`violations`: ``joint_limits`` [rad], ``velocity_limits`` [rad/s], one per
            obstacle), ``max_violation``, ``max_velocity`` [rad/s] and ``max_acceleration``
            [rad/s²] per joint, ``tracking_error``, ``rate``, ``samples``.
        """
        return trajectory.check(self, rate, substeps)


def _json_tolerances(tolerances) -> dict[str, float | str]:
    """The tolerances as JSON (``inf``, a switched-off check, as the string ``"inf"``)."""
    return {k: v if np.isfinite(v) else str(v) for k, v in Tolerances.of(tolerances).as_dict().items()}


def guess_controls(guess, problem: Problem) -> np.ndarray:
    """The node controls V (N+1, n − m) of an ``initial_guess``: a Solution on the problem's grid
    or an array.

    Raises:
        InvalidOptionError: Not a Solution or array of the problem's control shape, or not finite.
    """
    shape = (problem.N + 1, problem.n - problem.m)
    if isinstance(guess, Solution):
        U = np.asarray(guess.v, float)
    else:
        try:
            U = np.array(guess, dtype=float)
        except (TypeError, ValueError) as e:
            raise InvalidOptionError(
                f"initial_guess must be a Solution or controls of shape {shape}, got {type(guess).__name__}"
            ) from e
    if U.shape != shape:
        raise InvalidOptionError(f"initial_guess has controls of shape {U.shape}; the problem needs {shape}")
    if not np.all(np.isfinite(U)):
        raise InvalidOptionError("initial_guess has non-finite controls")
    return U


def _check_singular(problem: Problem, theta: np.ndarray, Q: float, v=None) -> None:
    """Raise on a non-finite motion, warn near a singularity; both name the first time.

    A non-finite motion or cost is reported as what caused it: non-finite controls
    (InvalidOptionError), a task velocity ẋ(t) that is not finite at an integrator stage time or
    a pose cost p(θ) that is not finite at a finite pose (InvalidProblemError), else a
    singularity (SingularityError).
    """
    t = problem.t
    if v is not None and not np.all(np.isfinite(v)):
        k = int(np.flatnonzero(~np.all(np.isfinite(np.reshape(v, (len(v), -1))), axis=1))[0])
        raise InvalidOptionError(f"the controls are not finite (first at node {k}, t = {t[k]:.6g} s)")
    bad = np.flatnonzero(~np.all(np.isfinite(theta), axis=1))
    if bad.size or not np.isfinite(Q):
        _check_nonfinite_cause(problem, theta, Q)
        if not bad.size:
            raise InvalidProblemError(
                f"the cost Q* = {Q} is not finite although the motion is: a term of the cost overflows "
                "between the nodes (check the pose cost and the penalty weights)"
            )
        k = int(bad[0]) if bad.size else 0
        raise SingularityError(
            f"the motion is not finite from t = {t[k]:.6g} s on (Q* = {Q}): the task drives the arm "
            "through a singularity; use Problem(damping=...) or another initial pose",
            time=float(t[k]),
        )
    model = problem.model
    det = np.array(model.manipulability.map(t.size)(theta.T)).ravel()
    low = np.flatnonzero(det < problem.singularity_threshold)
    if low.size:
        k = int(low[0])
        warnings.warn(
            SingularityWarning(
                f"det(J Jᵀ) = {det[k]:.3g} < {problem.singularity_threshold:g} at t = {t[k]:.6g} s: "
                "the motion passes close to a singularity"
            ),
            stacklevel=3,
        )
    else:
        warn_degenerate_basis(problem, theta, t, stacklevel=4)


def warn_degenerate_basis(problem: Problem, theta, t, stacklevel: int = 3) -> bool:
    """Warn (:class:`~redres.SingularityWarning`) where the null-space coordinates degenerate.

    For n − m >= 2: where σ_min(P E) of the model's joint directions falls below
    :data:`BASIS_THRESHOLD` at one of the poses ``theta`` (K, n) (at times ``t`` (K,) [s]), the
    controls there are ill-defined and the solvers may stall. The warning names the first time
    and the choice of directions best conditioned over these poses (the remedy,
    ``Problem(null_directions=...)``).

    Returns:
        Whether it warned.
    """
    model = problem.model
    if model.null_directions is None:
        return False
    Js, t = model.jacobians(theta), np.atleast_1d(t)
    cond = basis_conditioning(Js, tuple(model.null_directions))
    low = np.flatnonzero(cond < BASIS_THRESHOLD)
    if not low.size:
        return False
    k = int(low[0])
    better, value = best_directions(Js)
    where = "along this motion" if len(t) > 1 else "at this start pose"
    fix = (
        f"Problem(null_directions={better}) keeps them at >= {value:.3g} {where}"
        if value >= BASIS_THRESHOLD
        else f"no choice of joints stays well conditioned {where}; try another start pose"
    )
    warnings.warn(
        SingularityWarning(
            f"{DEGENERATE_BASIS} at t = {t[k]:.6g} s: the projections of joint "
            f"directions {tuple(model.null_directions)} are dependent there (smallest singular value "
            f"{cond[k]:.3g} < {BASIS_THRESHOLD:g}), so the controls there are ill-defined and the "
            f"solvers may stall; {fix}"
        ),
        stacklevel=stacklevel,
    )
    return True


def _check_nonfinite_cause(problem: Problem, theta: np.ndarray, Q: float) -> None:
    """Raise InvalidProblemError if the task's velocity or the pose cost made a motion non-finite."""
    # every integrator stage time t_k + j h / (2 substeps) is on this grid
    ts = np.linspace(problem.t0, problem.tf, 2 * problem.N * problem.substeps + 1)
    xdot = problem.task.velocity(ts)
    bad = np.flatnonzero(~np.all(np.isfinite(xdot), axis=1))
    if bad.size:
        k = int(bad[0])
        raise InvalidProblemError(
            f"the task's velocity is not finite at t = {ts[k]:.6g} s (ẋ = {xdot[k].tolist()}): the task "
            f"{problem.task!r} must be differentiable with a finite rate on [t0, tf]"
        )
    ok = np.flatnonzero(np.all(np.isfinite(theta), axis=1))
    p = np.array(problem.pose_cost.map(ok.size)(theta[ok].T), dtype=float).ravel()
    bad = np.flatnonzero(~np.isfinite(p))
    if bad.size:
        k = int(ok[bad[0]])
        raise InvalidProblemError(
            f"the pose cost p(θ) is not finite at t = {problem.t[k]:.6g} s: p = {p[bad[0]]} at the finite "
            f"pose θ = {np.round(theta[k], 6).tolist()}; a pose cost must be finite wherever the arm goes"
        )
