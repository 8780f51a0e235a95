"""The checks of a motion a :class:`~redres.Solution` is made of: a non-finite motion or cost
reported by what caused it (non-finite controls, task velocity or pose cost, else a singularity),
and the warnings near a singularity (det(JJᵀ) below the problem's threshold) or where the
null-space coordinates degenerate (σ_min(P E) below :data:`BASIS_THRESHOLD`)."""

from __future__ import annotations

import warnings
from typing import TYPE_CHECKING

import numpy as np

from .._checks import nonfinite_rows
from ..exceptions import InvalidOptionError, InvalidProblemError, SingularityError, SingularityWarning
from ..model.symbolic.null_space import basis_conditioning, best_directions

if TYPE_CHECKING:
    from ..model.problem import Problem

__all__ = ["BASIS_THRESHOLD", "DEGENERATE_BASIS", "check_singular", "warn_degenerate_basis"]

#: A Solution warns where σ_min(P E) of its null-space directions falls below this at a node
#: (n − m >= 2; over 300 poses of the Panda's Γ(x(t₀)) it stayed above 0.021).
BASIS_THRESHOLD = 1e-3
#: How the SingularityWarning of :func:`warn_degenerate_basis` starts (a search ignores it for its starts).
DEGENERATE_BASIS = "the null-space coordinates degenerate"


def _first_singular_node(problem: Problem, theta: np.ndarray) -> int | None:
    """The first node at which det(J Jᵀ) falls below the problem's singularity threshold, or None."""
    det = np.array(problem.model.manipulability.map(theta.shape[0])(theta.T)).ravel()
    low = np.flatnonzero(det < problem.singularity_threshold)
    return int(low[0]) if low.size else None


def check_singular(problem: Problem, theta: np.ndarray, Q: float, v=None) -> None:
    """Raise on a non-finite motion, warn near a singularity; both name the first time.

    A non-finite motion or cost is reported as what caused it: non-finite controls
    (InvalidOptionError), a task velocity ẋ(t) that is not finite at an integrator stage time or
    a pose cost p(θ) that is not finite at a finite pose (InvalidProblemError), else a
    singularity (SingularityError).
    """
    t = problem.t
    if v is not None and not np.all(np.isfinite(v)):
        k = int(nonfinite_rows(v)[0])
        raise InvalidOptionError(f"the controls are not finite (first at node {k}, t = {t[k]:.6g} s)")
    bad = nonfinite_rows(theta)
    if bad.size or not np.isfinite(Q):
        _check_nonfinite_cause(problem, theta, Q)
        if bad.size:
            k, what = int(bad[0]), "the motion is not finite"
        else:
            near = _first_singular_node(problem, theta)
            if near is None:
                raise InvalidProblemError(
                    f"the cost Q* = {Q} is not finite although the motion is: a term of the cost "
                    "overflows between the nodes (check the pose cost and the penalty weights)"
                )
            k, what = near, "the cost is not finite, the motion singular"
        raise SingularityError(
            f"{what} from t = {t[k]:.6g} s on (Q* = {Q}): the task drives the arm "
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
    bad = nonfinite_rows(xdot)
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
