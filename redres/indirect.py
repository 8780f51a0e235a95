r"""Stage 1: the paper's indirect method (Section 4.1), and two faster descents of the same cost.

All three methods work on the controls U = (u_0 ... u_{N-1}) of the problem's grid and call
only the Model's Functions (``step`` for the states, ``costate_step``/``dHdu`` for the
Pontryagin gradient, ``adjoint_step`` for the exact discrete gradient).

``method="paper"``
    Steps 1–4 of Section 4.1: integrate eqs. (17)–(18) forward, set ψ(t_f), ψ_{n+1}(t_f) from
    the boundary conditions, integrate eqs. (19)–(20) backward, and update every node with
    eq. (32), :math:`u_k \leftarrow u_k - K_u\,\partial\mathcal H/\partial u(t_k)`, until
    :math:`T_c \le \epsilon` or M iterations (eq. 33).

    **The gain and the interval length.** The discrete gradient is
    :math:`\partial Q^*/\partial u_k \approx h\,\partial\mathcal H/\partial u(t_k)`, so eq. (32)
    is gradient descent on :math:`Q^*(U)` with step :math:`K_u/h`. It is stable when
    :math:`K_u/h < 2/\lambda_{max}`, where the largest curvature of :math:`Q^*(U)` is set by the
    periodic weight: :math:`\lambda_{max} \approx h\,(\lVert W\rVert + K_f (t_f - t_0))`. Hence
    the default gain :math:`K_u = 1/(\lVert W\rVert + \max K_t + \max K_f\,(t_f - t_0))`,
    independent of N (1/1001 on the unconstrained paper example). The slow modes then contract
    by about :math:`1 - K_u\,\lambda_{min}/h` per iteration, which is why the paper's method
    needs thousands of iterations when K_f is large. The state penalty ½k_f θ_{n+1}² adds
    curvature that grows with the violation itself; on the constrained example, from u⁽⁰⁾ = 0,
    gains above about 3e-5 diverge (measured), so pass ``gain=1e-5`` there or use
    ``"armijo"``/``"lbfgs"``. A diverging run stops with status ``diverged``.

``method="armijo"``
    The same Pontryagin direction −∂𝓗/∂u(t_k), with a backtracking (Armijo) line search on Q*:
    every accepted iteration decreases Q*, whatever the initial gain.

``method="lbfgs"``
    L-BFGS on the exact gradient of the discretized Q*(U), from the discrete costate recursion
    (the adjoint of the interval integrator). Its optimum is the direct method's optimum.

At each iteration the controls are replaced by their effective, null-space values
ū_k = P(θ_k)u_k (which leaves Q* unchanged); with u_k in the null space, the continuous and the
discrete costates agree to O(h).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable

import numpy as np

from . import _checks
from .exceptions import InvalidOptionError
from .model import Model
from .problem import Problem
from .solution import Solution, guess_controls

__all__ = ["METHODS", "initial_pose_gradient", "solve_indirect"]

METHODS = ("paper", "armijo", "lbfgs")
#: Default termination constant ε of eq. (33) for each method (on T_c, in cost²·s units).
DEFAULT_TOL = {"paper": 1e-4, "armijo": 1e-6, "lbfgs": 1e-9}
#: Default iteration limit M of eq. (33) for each method.
DEFAULT_MAX_ITER = {"paper": 5000, "armijo": 5000, "lbfgs": 2000}


def default_gain(problem: Problem) -> float:
    """The default K_u of eq. (32): 1 / (‖W‖ + max K_t + max K_f (t_f − t₀)) (module docstring)."""
    kf = float(problem.K_f.max()) if problem.boundary == "periodic" else 0.0
    kt = float(problem.K_t.max(initial=0.0))
    return 1.0 / (np.linalg.norm(problem.W, 2) + kt + kf * (problem.tf - problem.t0))


def solve_indirect(
    problem: Problem,
    method: str = "paper",
    *,
    theta0=None,
    gain: float | np.ndarray | None = None,
    tol: float | None = None,
    max_iter: int | None = None,
    initial_guess: Solution | None = None,
    memory: int = 10,
    callback: Callable[[int, float, float], None] | None = None,
) -> Solution:
    """Solve the first stage (θ(t₀) given) by the paper's steepest descent or a faster variant.

    Args:
        problem: The problem.
        method: ``"paper"``, ``"armijo"`` or ``"lbfgs"`` (see the module docstring).
        theta0: The initial pose θ(t₀) [rad], shape (n,) (projected onto Γ(x(t₀))); default
            ``problem.theta0``.
        gain: K_u of eq. (32): a scalar or the diagonal, shape (n,); for ``"armijo"`` the
            first trial step. Default :func:`default_gain`.
        tol: ε of eq. (33): stop when T_c <= tol. For ``"lbfgs"`` T_c is computed from the exact
            discrete gradient, Σ_k ‖∂Q/∂u_k‖²/h. Default :data:`DEFAULT_TOL`.
        max_iter: M of eq. (33). Default :data:`DEFAULT_MAX_ITER`.
        initial_guess: A Solution, or controls of shape (N, n), to start the iteration from
            (default u⁽⁰⁾ = 0).
        memory: Number of L-BFGS correction pairs.
        callback: Called as ``callback(j, Q, T_c)`` after every iteration.

    Returns:
        A :class:`~redres.Solution` with ``psi`` (N+1, n), ``penalty_costate``, and ``history``
        arrays ``cost``, ``T_c`` and ``step`` (one entry per iteration, the first for u⁽⁰⁾).
        ``converged`` is True when T_c <= tol was met, False when M was reached first.
    """
    _checks.choice("method", method, METHODS, InvalidOptionError)
    n, N = problem.n, problem.N
    tol = DEFAULT_TOL[method] if tol is None else float(tol)
    max_iter = DEFAULT_MAX_ITER[method] if max_iter is None else max_iter
    if not np.isfinite(tol) or tol < 0:
        raise InvalidOptionError(f"tol must be finite and >= 0, got {tol}")
    max_iter = _checks.integer("max_iter", max_iter, 0, InvalidOptionError)
    start_pose = problem.start_pose(theta0)
    K = default_gain(problem) if gain is None else np.asarray(gain, float)
    if K.shape not in ((), (n,)) or not np.all(np.isfinite(K)) or np.any(K <= 0):
        raise InvalidOptionError(f"gain must be > 0, a scalar or shape ({n},), got {gain!r}")
    memory = _checks.integer("memory", memory, 1, InvalidOptionError)
    U0 = np.zeros((N, n)) if initial_guess is None else guess_controls(initial_guess, problem)

    start = time.perf_counter()
    run = _lbfgs if method == "lbfgs" else _steepest
    U, hist, status, info = run(problem.model, start_pose, U0, K, tol, max_iter, method, memory, callback)
    solve_time = time.perf_counter() - start

    model = problem.model
    iters = len(hist["cost"]) - 1
    Tc = hist["T_c"][-1]
    message = {
        "converged": f"T_c = {Tc:.3g} <= tol = {tol:g} after {iters} iterations",
        "max_iter": f"reached max_iter = {max_iter} with T_c = {Tc:.3g} > tol = {tol:g}",
        "diverged": f"Q* grew past 10x its start at iteration {iters + 1}: the gain {np.max(K):.3g} is "
        "too large for this problem's curvature; lower it or use method='armijo' (best iterate returned)",
        "stalled": f"the line search found no decrease at iteration {iters + 1} (T_c = {Tc:.3g}); for the "
        "Pontryagin direction this is the O(h) gap between the continuous and discrete gradients; "
        "method='lbfgs' descends the discrete Q* exactly",
    }[status]
    sol = Solution.from_controls(
        problem,
        U,
        theta0=start_pose,
        converged=status == "converged",
        status=status,
        solver_status=status,
        message=message,
        solver=f"indirect:{method}",
        iterations=iters,
        solve_time=solve_time,
        history={k: np.asarray(v, float) for k, v in hist.items()},
        extras={"tol": tol, "max_iter": int(max_iter), "gain": np.asarray(K).tolist(), **info},
    )
    if method == "lbfgs":
        sol.psi = model.gradient(start_pose, sol.u).costates
        sol.penalty_costate = float(problem.k_f * sol.penalty_state[-1])
    else:
        c = model.costates(sol.theta, sol.penalty_state, sol.u)
        sol.psi, sol.penalty_costate = c.psi, c.penalty_costate
    return sol


def _evaluate(model: Model, theta0: np.ndarray, U: np.ndarray):
    """Q*, the effective controls, the Pontryagin gradient ∂𝓗/∂u and T_c for controls U."""
    Q, _, traj = model.cost(theta0, U)
    Ub = model.null_controls(traj.theta, U)
    c = model.costates(traj.theta, traj.penalty_state, Ub)
    return Q, Ub, c.dH_du, c.T_c


def _steepest(model, theta0, U, K, tol, max_iter, method, memory, callback):
    """Eq. (32) with a fixed gain ("paper") or with a backtracking line search ("armijo").

    A fixed gain that is too large for the problem's curvature makes Q* grow; the iteration
    then stops with status ``diverged`` and returns the best iterate, never NaN.
    """
    Q, U, d, Tc = _evaluate(model, theta0, U)
    hist = {"cost": [Q], "T_c": [Tc], "step": [0.0]}
    best = (Q, U)
    step = K
    backtracks = 0
    for j in range(max_iter):
        if Tc <= tol:
            status = "converged"
            break
        if method == "paper":
            trial = _evaluate(model, theta0, U - K * d)
            if not np.isfinite(trial[0]) or trial[0] > 10 * hist["cost"][0] + 1.0:
                status = "diverged"
                break
        else:
            step = step * 2.0  # try a longer step after each success
            while True:
                trial = _evaluate(model, theta0, U - step * d)
                # Armijo on Q*: the directional derivative along −d is ≈ −Σ h‖d‖² = −T_c
                if trial[0] <= Q - 1e-4 * np.mean(step) * Tc:
                    break
                step = step * 0.5
                backtracks += 1
                if np.max(step) < 1e-14 * np.max(K):
                    break
            if not trial[0] <= Q - 1e-4 * np.mean(step) * Tc:
                status = "stalled"
                break
        Q, U, d, Tc = trial
        if Q < best[0]:
            best = (Q, U)
        hist["cost"].append(Q)
        hist["T_c"].append(Tc)
        hist["step"].append(float(np.mean(step)))
        if callback is not None:
            callback(j + 1, Q, Tc)
    else:
        status = "converged" if Tc <= tol else "max_iter"
    return best[1] if status == "diverged" else U, hist, status, {"backtracks": backtracks}


def _lbfgs(model, theta0, U, K, tol, max_iter, method, memory, callback):
    """L-BFGS (two-loop recursion) with a backtracking Armijo line search on the exact gradient."""
    h = model.h

    def fg(v):
        gr = model.gradient(theta0, v.reshape(U.shape))
        return gr.value, gr.controls.ravel()

    x = U.ravel().copy()
    Q, g = fg(x)
    hist = {"cost": [Q], "T_c": [float(g @ g / h)], "step": [0.0]}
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
            q *= float(np.mean(K)) / h  # the paper's step K_u/h for the first iteration
        for (s, y), a in zip(zip(S, Y, strict=True), reversed(alphas), strict=True):
            q += s * (a - (y @ q) / (y @ s))
        d = -q
        slope = g @ d
        if slope >= 0:  # not a descent direction: restart from the gradient
            S.clear(), Y.clear()
            d, slope = -g * float(np.mean(K)) / h, -(g @ g) * float(np.mean(K)) / h
        t = 1.0
        while True:
            Qn, gn = fg(x + t * d)
            evals += 1
            if Qn <= Q + 1e-4 * t * slope:
                break
            t *= 0.5
            if t < 1e-12:
                return x.reshape(U.shape), hist, "stalled", {"evaluations": evals}
        s, y = t * d, gn - g
        if s @ y > 1e-12 * np.linalg.norm(s) * np.linalg.norm(y):
            S.append(s)
            Y.append(y)
        x, Q, g = x + s, Qn, gn
        hist["cost"].append(Q)
        hist["T_c"].append(float(g @ g / h))
        hist["step"].append(t)
        if callback is not None:
            callback(j + 1, Q, hist["T_c"][-1])
    return (
        x.reshape(U.shape),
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
    grad = pb.model.gradient(solution.theta[0], solution.u).initial_pose
    return np.array(pb.model.null_basis(solution.theta[0])) @ grad
