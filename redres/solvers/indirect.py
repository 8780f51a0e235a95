r"""Stage 1: the paper's indirect method (Section 4.1), and two faster descents of the same cost.

All three variants work on the node controls V = (v_0 ... v_N) of the problem's grid (null-space
coordinates held to first order between nodes, see :mod:`redres.model`) and call only the
Model's Functions: ``step`` for the states; ``adjoint_step`` for the costates of the discrete
problem (λ_k = ∂Q*/∂θ_k, its exact gradient); ``costate_step``/``dH_du`` for the continuous
costates of eq. (19), when asked for.

``variant="paper"``
    Steps 1–4 of Section 4.1: integrate eqs. (17)–(18) forward, set the costates at t_f from the
    boundary conditions, integrate them backward, and update every node with eq. (32),
    :math:`v_k \leftarrow v_k - K_u\,\partial\mathcal H/\partial v(t_k)`, until
    :math:`T_c \le \epsilon` or M iterations (eq. 33), with two safeguards that keep that
    structure (measured on the paper's examples, where the plain method diverged at iteration 1
    with its default gain on the constrained one):

    - **the costates of the discrete problem** (``costates="discrete"``, the default): the
      backward sweep is the adjoint of the integrator, so ∂𝓗/∂v_k = (∂Q*/∂v_k)/(h w_k) is exactly
      the gradient of the cost being minimized (w_k the trapezoid weight of node k). With the
      continuous costates of eq. (19) (``costates="continuous"``) ∂𝓗/∂u does not vanish at the
      discrete optimum (T_c = 2.2e-3 there at N = 100 on the constrained example, above the
      default ε = 1e-4; with piecewise-constant node controls it is 0.31 and the descent stalled 0.26 %
      above the optimum);
    - **a gain that backs off**: a step that increases Q* is rejected and K_u halved; an
      accepted one multiplies K_u by 1.2. The start is the classic
      :math:`K_u = 1/(\lVert W\rVert + \max K_t + \max K_f\,(t_f - t_0))` (eq. 32's step is
      :math:`K_u/h` in Q*(V), whose largest curvature is about
      :math:`h(\lVert W\rVert + K_f(t_f - t_0))`).

``variant="armijo"``
    The same direction with a backtracking (Armijo) line search on Q*: every accepted iteration
    decreases Q* by at least a fraction of the predicted decrease.

``variant="lbfgs"``
    L-BFGS on the exact gradient of the discretized Q*(V). Its optimum is the direct method's.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

import numpy as np

from .. import _checks
from .._interrupts import raise_interrupts
from ..exceptions import InvalidOptionError
from ..model.problem import Problem
from ..model.symbolic import Model
from ..results.singular import warn_degenerate_basis
from ..results.solution import Solution, guess_controls
from ..results.verdict import Tolerances
from . import kernels
from .cycle import staged, stages
from .registry import SolverSpec, register_solver

__all__ = ["METHODS", "VARIANTS", "initial_pose_gradient", "solve_indirect"]

#: The variants of the indirect method (``variant=``).
VARIANTS = ("paper", "armijo", "lbfgs")
METHODS = VARIANTS  # their name before 0.5
COSTATES = ("discrete", "continuous")
#: Default termination constant ε of eq. (33) for each variant (on T_c, in cost²·s units).
DEFAULT_EPSILON = {"paper": 1e-4, "armijo": 1e-6, "lbfgs": 1e-9}
#: Default iteration limit M of eq. (33) for each variant.
DEFAULT_MAX_ITER = {"paper": 5000, "armijo": 5000, "lbfgs": 2000}


def default_gain(problem: Problem) -> float:
    """The default K_u of eq. (32): 1 / (‖W‖ + max K_t + max K_f (t_f − t₀)) (module docstring)."""
    kf = float(problem.periodic_weights.max()) if problem.closes_positions else 0.0
    kt = float(problem.velocity_penalty_weights.max(initial=0.0))
    return float(1.0 / (np.linalg.norm(problem.velocity_weight, 2) + kt + kf * (problem.tf - problem.t0)))


def solve_indirect(
    problem: Problem,
    variant: str = "paper",
    *,
    theta0=None,
    gain: float | np.ndarray | None = None,
    epsilon: float | None = None,
    max_iter: int | None = None,
    initial_guess: Solution | np.ndarray | None = None,
    memory: int = 10,
    costates: str = "discrete",
    callback: Callable[[int, float, float], None] | None = None,
    tolerances: Tolerances | dict | None = None,
    phases: str = "auto",
    **renamed,
) -> Solution:
    """Solve the first stage (θ(t₀) given) by the paper's steepest descent or a faster variant.

    Args:
        problem: The problem.
        variant: ``"paper"``, ``"armijo"`` or ``"lbfgs"`` (see the module docstring); ``method=``
            is its deprecated name.
        theta0: The initial pose θ(t₀) [rad], shape (n,) (projected onto Γ(x(t₀))); default
            ``problem.theta0``.
        gain: K_u of eq. (32), the first gain of the safeguarded iteration: a scalar or the
            diagonal, shape (n − m,). Default :func:`default_gain`.
        epsilon: ε of eq. (33), the stopping test: stop when T_c = Σ_k h w_k ‖∂𝓗/∂v_k‖² <= ε
            (with the discrete costates, Σ_k ‖∂Q*/∂v_k‖²/(h w_k)). Default
            :data:`DEFAULT_EPSILON`. (``tol=`` is its deprecated name.)
        max_iter: M of eq. (33). Default :data:`DEFAULT_MAX_ITER`.
        initial_guess: A Solution, or node controls V of shape (N+1, n − m), to start the
            iteration from (default v⁽⁰⁾ = 0).
        memory: Number of L-BFGS correction pairs.
        costates: ``"discrete"`` (the adjoint of the integrator: the exact gradient of the
            discrete Q*) or ``"continuous"`` (eq. 19 integrated backward, the paper's), for
            the variants ``"paper"`` and ``"armijo"``.
        callback: Called as ``callback(j, Q, T_c)`` after every iteration.
        tolerances: The :class:`~redres.Tolerances` (or a dict of some) that the Solution's
            verdict judges by; default 1e-3 in every unit (see :mod:`redres.results.verdict`).
        phases: ``"auto"`` (default): for ``boundary="periodic"`` the staged solve of
            :mod:`redres.solvers.cycle`: without an initial guess the descent closes the cycle
            in positions first (the rate term off), then descends the problem itself from there,
            then, if the verdict finds the cycle open, with K_f and K_r raised ×10 per round (at
            most ×1000) until it closes. ``"one"``: one descent of the problem as given.

    Returns:
        A :class:`~redres.Solution` with ``psi`` (N+1, n), ``penalty_costate``, and ``history``
        arrays ``cost``, ``T_c`` and ``step`` (one entry per iteration, the first for u⁽⁰⁾).
        ``converged`` is True when T_c <= ε was met, False when M was reached first. A staged
        solve returns its last phase kept (its ``history`` and T_c that phase's, at its scales),
        ``iterations`` and ``solve_time`` summed over the phases, ``extras["phases"]`` and
        ``extras["cycle_scales"]``.
    """
    now = _checks.renamed("solve_indirect", renamed, {"tol": "epsilon", "method": "variant"})
    epsilon, variant = now.get("epsilon", epsilon), now.get("variant", variant)
    variant = _checks.choice("variant", variant, VARIANTS, InvalidOptionError)
    _checks.choice("costates", costates, COSTATES, InvalidOptionError)
    tolerances = Tolerances.of(tolerances)
    N, r = problem.N, problem.n - problem.m
    tol = DEFAULT_EPSILON[variant] if epsilon is None else float(epsilon)
    max_iter = DEFAULT_MAX_ITER[variant] if max_iter is None else max_iter
    if not np.isfinite(tol) or tol < 0:
        raise InvalidOptionError(f"epsilon must be finite and >= 0, got {tol}")
    max_iter = _checks.integer("max_iter", max_iter, 0, InvalidOptionError)
    kernels.restore_model(problem)  # a cached entry's model, before anything builds one
    start_pose = problem.start_pose(theta0)
    warn_degenerate_basis(problem, start_pose, problem.t0)  # before a descent that may stall there
    K = default_gain(problem) if gain is None else np.asarray(gain, float)
    if np.shape(K) not in ((), (r,)) or not np.all(np.isfinite(K)) or np.any(K <= 0):
        raise InvalidOptionError(f"gain must be > 0, a scalar or shape ({r},), got {gain!r}")
    memory = _checks.integer("memory", memory, 1, InvalidOptionError)

    def phase(guess, scales: tuple[float, float]) -> Solution:
        V0 = np.zeros((N + 1, r)) if guess is None else guess_controls(guess, problem)
        start = time.perf_counter()
        with raise_interrupts():  # a Ctrl-C inside a CasADi call can surface as a SystemError
            if variant == "lbfgs":
                V, hist, status, info = _lbfgs(
                    problem.model, start_pose, V0, K, tol, max_iter, memory, callback, scales
                )
            else:
                direction = _Direction(problem.model, start_pose, costates, scales)
                V, hist, status, info = _steepest(direction, V0, K, tol, max_iter, variant, callback)
        solve_time = time.perf_counter() - start
        iters = len(hist["cost"]) - 1
        message = _stop_message(status, hist["T_c"][-1], tol, iters, max_iter, variant, costates)
        return Solution.from_controls(
            problem,
            V,
            theta0=start_pose,
            converged=status == "converged",
            status=status,
            solver_status=status,
            message=message,
            solver="indirect",
            formulation=variant,
            iterations=iters,
            solve_time=solve_time,
            tolerances=tolerances,
            history={k: np.asarray(v, float) for k, v in hist.items()},
            extras={
                "epsilon": tol,
                "max_iter": int(max_iter),
                "gain": np.asarray(K).tolist(),
                "costates": "discrete" if variant == "lbfgs" else costates,
                **info,
            },
        )

    sol = staged(phase, initial_guess) if stages(problem, phases) else phase(initial_guess, (1.0, 1.0))
    _attach_costates(sol, problem, start_pose, "discrete" if variant == "lbfgs" else costates)
    return sol


def _stop_message(
    status: str, Tc: float, tol: float, iters: int, max_iter: int, variant: str, costates: str
) -> str:
    """The Solution's message for the stopping ``status`` (converged, max_iter or stalled)."""
    return {
        "converged": f"T_c = {Tc:.3g} <= epsilon = {tol:g} after {iters} iterations",
        "max_iter": f"reached max_iter = {max_iter} with T_c = {Tc:.3g} > epsilon = {tol:g}",
        "stalled": f"no step along the direction decreased Q* at iteration {iters + 1} (T_c = {Tc:.3g})"
        + (
            "; with costates='continuous' this is the O(h) gap between the continuous and the discrete "
            "gradient: costates='discrete' descends the discrete Q* exactly"
            if costates == "continuous" and variant != "lbfgs"
            else ""
        ),
    }[status]


def _attach_costates(sol: Solution, problem: Problem, start_pose: np.ndarray, costates: str) -> None:
    """Set ``sol.psi`` and ``sol.penalty_costate``: the discrete costates of the exact gradient, or
    (``costates="continuous"``) the paper's, integrated backward (eqs. 19–20)."""
    model = problem.model
    if costates == "discrete":
        sol.psi = model.gradient(start_pose, sol.v).costates
        sol.penalty_costate = float(problem.state_terminal_weight * sol.penalty_state[-1])
    else:
        c = model.costates(sol.theta, sol.penalty_state, sol.v)
        sol.psi, sol.penalty_costate = c.psi, c.penalty_costate


def _tc(model: Model, dQdV: np.ndarray) -> float:
    """T_c of the discrete gradient: Σ_k ‖∂Q*/∂v_k‖² / (h w_k)."""
    return float(np.sum(dQdV**2 / (model.h * model.node_weights[:, None])))


class _Direction:
    """Q*(V) and the Pontryagin direction ∂𝓗/∂v at the nodes, with its T_c (eq. 31)."""

    def __init__(
        self, model: Model, theta0: np.ndarray, costates: str, scales: tuple[float, float] = (1.0, 1.0)
    ):
        self.model, self.theta0, self.costates, self.scales = model, theta0, costates, scales

    def __call__(self, V: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, float]:
        m = self.model
        if self.costates == "discrete":
            gr = m.gradient(self.theta0, V, self.scales)
            return gr.value, V, gr.controls / (m.h * m.node_weights[:, None]), _tc(m, gr.controls)
        Q, _, traj = m.cost(self.theta0, V, self.scales)
        c = m.costates(traj.theta, traj.penalty_state, V, self.scales)
        return Q, V, c.dH_du, c.T_c


def _steepest(direction: _Direction, V, K, tol, max_iter, variant, callback):
    """Eq. (32) with a gain that backs off ("paper") or with an Armijo line search ("armijo").

    "paper": a step that does not decrease Q* is rejected and the gain halved; an accepted step
    grows it by 1.2. "armijo": the step must decrease Q* by 1e-4 of the predicted decrease
    K·T_c; it doubles after each success. Both stop ``stalled`` when the gain falls below 1e-14
    of its start.
    """
    grow, accept = (1.2, 0.0) if variant == "paper" else (2.0, 1e-4)
    Q, V, d, Tc = direction(V)
    hist = {"cost": [Q], "T_c": [Tc], "step": [0.0]}
    step, K0 = K, float(np.max(K))
    rejected = 0
    status = "max_iter"
    for j in range(max_iter):
        if Tc <= tol:
            status = "converged"
            break
        while True:
            trial = direction(V - step * d)
            if np.isfinite(trial[0]) and trial[0] <= Q - accept * float(np.mean(step)) * Tc:
                break
            step = step * 0.5
            rejected += 1
            if np.max(step) < 1e-14 * K0:
                break
        if np.max(step) < 1e-14 * K0:
            status = "stalled"
            break
        Q, V, d, Tc = trial
        hist["cost"].append(Q)
        hist["T_c"].append(Tc)
        hist["step"].append(float(np.mean(step)))
        step = step * grow
        if callback is not None:
            callback(j + 1, Q, Tc)
    else:
        status = "converged" if Tc <= tol else "max_iter"
    return V, hist, status, {"rejected_steps": rejected}


def _lbfgs(model, theta0, V, K, tol, max_iter, memory, callback, scales=(1.0, 1.0)):
    """L-BFGS (two-loop recursion) with a backtracking Armijo line search on the exact gradient
    (of Q* with D's cycle terms scaled by ``scales``)."""
    h = model.h
    w = np.repeat(model.node_weights, V.shape[1])

    def fg(x):
        gr = model.gradient(theta0, x.reshape(V.shape), scales)
        return gr.value, gr.controls.ravel()

    x = V.ravel().copy()
    Q, g = fg(x)
    with np.errstate(over="ignore", invalid="ignore"):
        T_c = float(g @ (g / w) / h)
    hist = {"cost": [Q], "T_c": [T_c], "step": [0.0]}
    if not (np.isfinite(Q) and np.isfinite(T_c)):  # no descent from there: the Solution says why
        return x.reshape(V.shape), hist, "stalled", {"evaluations": 1}
    S: deque = deque(maxlen=memory)
    Y: deque = deque(maxlen=memory)
    evals = 1
    for j in range(max_iter):
        if hist["T_c"][-1] <= tol:
            break
        q = g.copy()
        alphas = []
        for s, y in reversed(list(zip(S, Y, strict=True))):
            a = (s @ q) / (y @ s)
            alphas.append(a)
            q -= a * y
        if S:
            q *= (S[-1] @ Y[-1]) / (Y[-1] @ Y[-1])
        else:
            q *= float(np.mean(K)) / (h * w)  # the paper's step K_u/(h w_k) for the first iteration
        for (s, y), a in zip(zip(S, Y, strict=True), reversed(alphas), strict=True):
            q += s * (a - (y @ q) / (y @ s))
        d = -q
        slope = g @ d
        if slope >= 0:  # not a descent direction: restart from the gradient
            S.clear()
            Y.clear()
            d = -g * float(np.mean(K)) / (h * w)
            slope = g @ d
        t = 1.0
        while True:
            Qn, gn = fg(x + t * d)
            evals += 1
            if Qn <= Q + 1e-4 * t * slope:
                break
            t *= 0.5
            if t < 1e-12:
                return x.reshape(V.shape), hist, "stalled", {"evaluations": evals}
        s, y = t * d, gn - g
        if s @ y > 1e-12 * np.linalg.norm(s) * np.linalg.norm(y):
            S.append(s)
            Y.append(y)
        x, Q, g = x + s, Qn, gn
        hist["cost"].append(Q)
        hist["T_c"].append(float(g @ (g / w) / h))
        hist["step"].append(t)
        if callback is not None:
            callback(j + 1, Q, hist["T_c"][-1])
    return (
        x.reshape(V.shape),
        hist,
        "converged" if hist["T_c"][-1] <= tol else "max_iter",
        {"evaluations": evals},
    )


def initial_pose_gradient(solution: Solution) -> np.ndarray:
    r"""Gradient of Q* with respect to θ(t₀) along the self-motion manifold Γ(x(t₀)).

    :math:`Z(\theta_0)\,(\lambda_0 + \partial D/\partial\theta_0)`, where :math:`\lambda_0` is the
    discrete costate at t₀ (≈ ψ(t₀)) and :math:`\partial D/\partial\theta_0 = -K_f(\theta_f -
    \theta_0)` is the periodic term's dependence on the start. At a stage-1 optimum this is
    dQ*_min/ds for a unit-speed motion of θ(t₀) along Γ (the envelope theorem), so Table 1's
    natural condition Zψ(t₀) = 0 is its stationarity; stage 2 uses it for local refinement.

    Returns:
        Shape (n − m,), in cost per radian of joint motion along the rows of Z(θ₀).
    """
    pb = solution.problem
    if pb is None:
        raise InvalidOptionError("the solution has no problem attached")
    grad = pb.model.gradient(solution.theta[0], solution.v).initial_pose
    return np.array(pb.model.null_basis(solution.theta[0])) @ grad


SPEC = register_solver(
    SolverSpec(
        "indirect",
        solve_indirect,
        options=("variant", "gain", "epsilon", "memory", "costates", "callback", "phases"),
        search_options={"variant": "lbfgs"},
        search_max_iter=1000,
        description="the paper's Pontryagin method: steepest descent (eq. 32), Armijo, L-BFGS",
    )
)
