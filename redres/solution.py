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

from ._io import atomic_write, jsonable
from .exceptions import FileFormatError, InvalidOptionError, SingularityError, SingularityWarning

if TYPE_CHECKING:
    from .problem import Problem

__all__ = ["STATUSES", "Solution", "ipopt_status"]

FILE_KIND = "redres.Solution"
FILE_VERSION = 1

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
        u: Piecewise-constant controls ū_k, shape (N, n), each in the null space of J(θ_k).
        cost: Q* of eq. (14), evaluated by the model for this motion (whatever the solver
            minimized, so that costs of different solvers compare).
        cost_terms: The parts of Q*: ``velocity`` (∫½gᵀWg), ``pose`` (k_h∫p),
            ``velocity_limit`` (∫ rate penalty), ``state_penalty`` (eq. 28), ``periodic`` (eq. 25).
        converged: Whether the solver met its own convergence test.
        status: How the solve ended, a word of :data:`STATUSES` (``converged``, ``max_iter``, ...).
        message: A sentence about how the solve ended.
        solver: Which solver and method made it (``"direct"``, ``"indirect:paper"``, ...).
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
    """

    t: np.ndarray
    theta: np.ndarray
    penalty_state: np.ndarray
    u: np.ndarray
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

    @classmethod
    def from_controls(cls, problem: Problem, u, theta0=None, **info) -> Solution:
        """Integrate the controls from θ(t₀) with the problem's model and fill in the cost.

        Args:
            problem: The problem.
            u: Controls, shape (N, n).
            theta0: Initial pose [rad], shape (n,); default ``problem.theta0``.
            **info: The other fields (``converged``, ``status``, ``message``, ``solver``, ...).
        """
        th0 = problem.start_pose() if theta0 is None else np.asarray(theta0, float)
        u = np.array(u, dtype=float).reshape(problem.N, problem.n)
        model = problem.model
        Q, terms, traj = model.cost(th0, u)
        _check_singular(problem, traj.theta, Q)
        u = model.null_controls(traj.theta, u)  # ū_k, what the motion used
        return cls(
            t=problem.t,
            theta=traj.theta,
            penalty_state=traj.penalty_state,
            u=u,
            cost=Q,
            cost_terms=terms,
            problem=problem,
            **info,
        )

    # -- derived quantities ----------------------------------------------------------------
    @property
    def success(self) -> bool:
        """Whether the solver converged."""
        return bool(self.converged)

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
        """Joint rates g(θ_k, u_k, t_k) [rad/s] at the nodes, shape (N+1, n) (the last uses u_{N-1})."""
        model = self._model()
        uu = np.vstack([self.u, self.u[-1]])
        return np.array(model.joint_rate.map(self.t.size)(self.theta.T, uu.T, self.t[None, :])).T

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

    @cached_property
    def _violations(self) -> dict[str, float]:
        return self._model().violations(self.theta, self.u)

    def violations(self) -> dict[str, float]:
        """Largest violation of each constraint group, measured on a fine time grid.

        Returns:
            ``{"joint_limits": [rad], "velocity_limits": [rad/s], <obstacle name>: ...}``,
            0 where satisfied (see :meth:`redres.Model.violations`).
        """
        return dict(self._violations)

    @property
    def max_violation(self) -> float:
        """The largest of :meth:`violations` (0 if there are no constraints)."""
        return max(self._violations.values(), default=0.0)

    def _problem(self) -> Problem:
        if self.problem is None:
            raise FileFormatError(
                "this Solution has no problem attached; load it with Solution.load(path, problem)"
            )
        return self.problem

    def _model(self):
        return self._problem().model

    def summary(self) -> dict[str, Any]:
        """A JSON-able dict of the headline numbers."""
        out = {
            "solver": self.solver,
            "success": bool(self.success),
            "converged": bool(self.converged),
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
            }
        return out

    def __repr__(self) -> str:
        return (
            f"Solution(solver={self.solver!r}, success={self.success}, status={self.status!r}, "
            f"cost={self.cost:.6g}, iterations={self.iterations}, solve_time={self.solve_time:.3g}s)"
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
            "success": bool(self.success),
            "converged": bool(self.converged),
            "status": self.status,
            "solver_status": self.solver_status,
            "message": self.message,
            "solver": self.solver,
            "iterations": int(self.iterations),
            "solve_time": float(self.solve_time),
            "build_time": float(self.build_time),
            "psi_e": None if self.penalty_costate is None else float(self.penalty_costate),
            "history_keys": sorted(self.history),
            "extras": jsonable(self.extras),
            "problem": None if self.problem is None else self.problem.describe(),
        }
        arrays = {"t": self.t, "theta": self.theta, "theta_e": self.penalty_state, "u": self.u}
        if self.psi is not None:
            arrays["psi"] = self.psi
        arrays |= {f"history.{k}": np.asarray(v) for k, v in self.history.items()}
        arrays["meta"] = np.array(json.dumps(meta))
        return atomic_write(path, lambda f: np.savez(f, **arrays))

    @classmethod
    def load(cls, path: str | os.PathLike, problem: Problem | None = None) -> Solution:
        """Read a file written by :meth:`save`.

        Args:
            path: The ``.npz`` file.
            problem: The problem it solves, to attach (needed for violations and plots).

        Raises:
            FileFormatError: The file is not a redres Solution of a version this code reads,
                or its arrays do not fit ``problem``.
        """
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
            meta = json.loads(str(data.pop("meta")))
        except (OSError, ValueError, KeyError) as e:
            raise FileFormatError(f"{path}: not a redres Solution file ({e})") from e
        if not isinstance(meta, dict) or meta.get("kind") != FILE_KIND:
            raise FileFormatError(f"{path}: not a redres Solution file (kind {meta.get('kind')!r})")
        if meta.get("version") != FILE_VERSION:
            raise FileFormatError(
                f"{path}: Solution file version {meta.get('version')!r}; this redres reads {FILE_VERSION}"
            )
        if problem is not None and data["theta"].shape != (problem.N + 1, problem.n):
            raise FileFormatError(
                f"{path}: theta has shape {data['theta'].shape}, problem needs {(problem.N + 1, problem.n)}"
            )
        history = {k: data.pop(f"history.{k}") for k in meta["history_keys"]}
        return cls(
            t=data["t"],
            theta=data["theta"],
            penalty_state=data["theta_e"],
            u=data["u"],
            psi=data.get("psi"),
            cost=meta["cost"],
            cost_terms=meta["cost_terms"],
            converged=meta.get("converged", meta["success"]),
            status=meta["status"],
            solver_status=meta.get("solver_status", ""),
            message=meta["message"],
            solver=meta["solver"],
            iterations=meta["iterations"],
            solve_time=meta["solve_time"],
            build_time=meta["build_time"],
            penalty_costate=meta["psi_e"],
            history=history,
            extras=meta["extras"],
            problem=problem,
        )


def guess_controls(guess, problem: Problem) -> np.ndarray:
    """The controls (N, n) of an ``initial_guess``: a Solution on the problem's grid or an array.

    Raises:
        InvalidOptionError: Not a Solution or array of the problem's control shape, or not finite.
    """
    shape = (problem.N, problem.n)
    if isinstance(guess, Solution):
        U = np.asarray(guess.u, float)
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


def _check_singular(problem: Problem, theta: np.ndarray, Q: float) -> None:
    """Raise on a non-finite motion, warn near a singularity; both name the first time."""
    t = problem.t
    bad = np.flatnonzero(~np.all(np.isfinite(theta), axis=1))
    if bad.size or not np.isfinite(Q):
        k = int(bad[0]) if bad.size else 0
        raise SingularityError(
            f"the motion is not finite from t = {t[k]:.6g} s on (Q* = {Q}): the task drives the arm "
            "through a singularity; use Problem(damping=...) or another initial pose",
            time=float(t[k]),
        )
    det = np.array(problem.model.manipulability.map(t.size)(theta.T)).ravel()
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
