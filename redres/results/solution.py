"""The one result type that every solver returns, and its ``.npz`` file format."""

from __future__ import annotations

import functools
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
)
from . import solution_file, trajectory
from .measurement import Measurement, measure
from .singular import check_singular
from .solution_file import FILE_KIND, FILE_VERSION
from .verdict import Tolerances, Verdict, verdict_of

if TYPE_CHECKING:
    from ..model.problem import Problem

__all__ = ["STATUSES", "Solution"]

#: The status words of every solver, with what they mean. The solver's own word (IPOPT's
#: ``return_status``, fatrop's return flag, ...) is kept beside it in :attr:`Solution.solver_status`;
#: each solver (each NLP backend of the direct method) maps its own words onto these.
STATUSES = {
    "converged": "the solver met its convergence test",
    "acceptable": "the solver stopped at its looser 'acceptable' tolerance",
    "max_iter": "the iteration limit was reached first",
    "diverged": "the cost grew without bound (best iterate returned)",
    "stalled": "the line search found no decrease",
    "infeasible": "the solver found the constraints infeasible",
    "interrupted": "the solve was interrupted (Ctrl-C)",
    "failed": "the solver failed for another reason (see solver_status and message)",
    "not_stationary": "loaded from a file whose controls fail the first-order check at load",
    "unverified": "loaded from a file; convergence could not be re-established (no problem, or a "
    "hard-constraint optimum whose multipliers a file cannot establish)",
}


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
        formulation: How the solver ran: ``"penalty"``, ``"hard"`` (with ``":free-pose"`` for a
            free initial pose) for the direct solver, ``"paper"``, ``"armijo"``, ``"lbfgs"`` (its
            variant) for the indirect one. (``method`` is its deprecated name.)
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
    formulation: str = ""

    @property
    def label(self) -> str:
        """``"<solver>:<formulation>"`` (e.g. ``"direct:penalty"``, ``"indirect:lbfgs"``), for tables
        and plots."""
        return f"{self.solver}:{self.formulation}" if self.formulation else self.solver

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
        check_singular(problem, traj.theta, Q, v)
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
        feasible = self.feasible  # first: without a problem, unknown (raises) whatever converged says
        return bool(self.converged) and feasible

    @property
    def feasible(self) -> bool:
        """Whether every check of :attr:`verdict` passed (limits, obstacles, rates, tracking, cycle)."""
        return self.verdict.feasible

    @property
    def verdict(self) -> Verdict:
        """The :class:`~redres.Verdict` on this motion at :attr:`tolerances`.

        Every check (joint limits [rad], obstacle penetration depth [length units], joint rates
        [rad/s], tracking [length units] and orientation [rad], periodicity [rad]) is measured
        at the nodes and at the sample instants between them (:mod:`redres.results.verdict`); the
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

    @property
    def measurement(self) -> Measurement:
        """What :attr:`verdict` judges: the raw measures (θ, rates, obstacle depths, tracking, the
        seam; :class:`~redres.results.measurement.Measurement`) at every instant it checks, the nodes
        and the samples between them; made once per solution (the figures mark the failures from
        it, :mod:`redres.reports.marks`).

        Raises:
            FileFormatError: No problem is attached.
        """
        return self._measurement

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
            "formulation": self.formulation,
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
            "formulation": self.formulation,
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

        ``converged``, ``status`` and ``message`` are never the file's: they are re-established
        by a first-order check at the loaded controls
        (:func:`~redres.results.solution_file.establish`: T_c of the exact gradient of Q* at most
        :data:`~redres.results.solution_file.STATIONARITY_TOLERANCE`), ``"not_stationary"`` where
        it fails, ``"unverified"`` (not converged) where it cannot be established: without a
        problem, or a hard-constraint optimum that needs its multipliers. The file's own flags are
        kept as claims in ``extras["file_claims"]``; ``solver_status`` is empty (no solver ran).
        ``success`` is then the check's ``converged`` and the recomputed verdict.

        Raises:
            FileFormatError: The file is not a redres Solution of a version this code reads
                (truncated, not a zip, too large, a bad metadata field, missing arrays), it does
                not fit ``problem``, or its stored motion or cost is not what its controls give
                (the message names what differs, file value first).
            FileAccessError: The file does not exist or cannot be read.
        """
        data, meta = solution_file.read(path, problem)
        history = {k: data.pop(f"history.{k}") for k in meta["history_keys"]}
        # files of redres <= 0.4 hold the formulation as "method", those before it as "<solver>:<method>"
        solver, _, formulation = str(meta["solver"]).partition(":")
        formulation = str(meta.get("formulation", meta.get("method", formulation)))
        extras = dict(meta["extras"])
        closure = extras.get("closure")
        flags = solution_file.establish(
            data, meta, problem, formulation, closure if isinstance(closure, str) else None
        )
        extras["file_claims"] = {
            "converged": meta.get("converged", meta["success"]),
            "status": meta["status"],
            "solver_status": meta.get("solver_status", ""),
            "message": meta["message"],
        }
        extras["loaded_check"] = {"T_c": flags.stationarity, "pose": flags.pose_stationarity}
        return cls(
            t=data["t"],
            theta=data["theta"],
            penalty_state=data["theta_e"],
            u=data["u"],
            v=data["v"],
            psi=data.get("psi"),
            cost=meta["cost"],
            cost_terms=meta["cost_terms"],
            converged=flags.converged,
            status=flags.status,
            solver_status="",
            message=flags.message,
            solver=solver,
            formulation=formulation,
            iterations=meta["iterations"],
            solve_time=meta["solve_time"],
            build_time=meta["build_time"],
            penalty_costate=meta["psi_e"],
            history=history,
            extras=extras,
            problem=problem,
        )

    # -- trajectories out (redres.results.trajectory) -----------------------------------------
    def sample(
        self, rate: float = 500.0, cycles: int = 1, substeps: int | None = None
    ) -> trajectory.SampledTrajectory:
        """Times, joint positions, velocities and accelerations at a controller's fixed rate.

        The model is integrated inside each interval from its node with the interval's held
        control (RK4), not interpolated between nodes; see :mod:`redres.results.trajectory`.

        Args:
            rate: Samples per second [Hz].
            cycles: Periods to write (> 1 only for a periodic problem); the positions repeat
                only up to :attr:`periodicity_error`.
            substeps: RK4 steps from the node to each sample; default the problem's (the
                samples at node times are then the nodes :attr:`theta` exactly).

        Returns:
            A :class:`redres.results.trajectory.SampledTrajectory`: ``t`` (K,) [s], ``q``, ``qd``,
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
        velocities [rad/s], accelerations [rad/s²] per row (see :func:`redres.results.trajectory.write_csv`).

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
                :func:`redres.results.trajectory.write_json_trajectory`). ``"ros"``: a ROS
                ``trajectory_msgs/JointTrajectory`` — ``joint_names`` and ``points`` with
                ``positions``, ``velocities``, ``accelerations`` and ``time_from_start``
                ``{"sec", "nanosec"}`` (ROS 2 ``builtin_interfaces/Duration``; see
                :func:`redres.results.trajectory.to_ros_dict`), without importing ROS.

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
            A :class:`redres.results.trajectory.TrajectoryCheck`: ``violations`` (the keys of
            :meth:`violations`: ``joint_limits`` [rad], ``velocity_limits`` [rad/s], one per
            obstacle), ``max_violation``, ``max_velocity`` [rad/s] and ``max_acceleration``
            [rad/s²] per joint, ``tracking_error``, ``rate``, ``samples``.
        """
        return trajectory.check(self, rate, substeps)


def _method_deprecated(stacklevel: int) -> None:
    warnings.warn(
        "Solution.method is now Solution.formulation (stage-2 searches keep method=)",
        DeprecationWarning,
        stacklevel=stacklevel + 1,
    )


def _get_method(self: Solution) -> str:
    _method_deprecated(2)
    return self.formulation


def _set_method(self: Solution, value: str) -> None:
    _method_deprecated(2)
    self.formulation = value


_dataclass_init = Solution.__init__


@functools.wraps(_dataclass_init)
def _init(self: Solution, *args, method: str | None = None, **kwargs) -> None:
    if method is not None:  # the name of formulation= before 0.5
        _method_deprecated(2)
        kwargs.setdefault("formulation", method)
    _dataclass_init(self, *args, **kwargs)


# set after the dataclass is made, so that dataclasses.replace and fields() never see ``method``
_METHOD = property(_get_method, _set_method, doc="Deprecated alias of :attr:`formulation`.")
setattr(Solution, "method", _METHOD)  # noqa: B010  (mypy: no attribute to assign on the class)
setattr(Solution, "__init__", _init)  # noqa: B010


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
