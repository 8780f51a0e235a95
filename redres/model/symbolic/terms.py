r"""The symbolic terms of the formulation (Sections 2–3 of the paper) that the
:class:`~redres.model.symbolic.model.Model` makes its Functions of: the task Jacobian and its damped
pseudoinverse, the joint rates g (eq. 11), the state constraints r(θ) <= 0 and the penalty rate
g_{n+1} (eqs. 6–8, 12), the running cost's terms (eq. 15), the Hamiltonian (eq. 16), the
velocity- and acceleration-limit excess (eqs. 9–10) and the terminal cost D (eqs. 25, 28).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

from .cholesky import cholesky, cholesky_solve

if TYPE_CHECKING:
    from .protocols import ModelFunctions, ProblemFields

__all__ = [
    "Formulation",
    "acceleration_penalty",
    "formulation",
    "rate_excess",
    "running_terms",
    "state_constraints",
    "terminal_cost",
]


class Formulation(NamedTuple):
    """The symbolic expressions of one problem in the symbols θ, u, t, ψ, ψ_{n+1}.

    Attributes:
        x: The end-effector position f(θ).
        J: The task Jacobian, (m, n): ∂f/∂θ, or the geometric one for a pose task.
        JJt: J Jᵀ, (m, m).
        J_pinv: J⁺ = Jᵀ(JJᵀ + λ²I)⁻¹, (n, m).
        u_null: The null-space part (I − J⁺J)u of the control, (n,).
        g: The joint rates g(θ, u, t) = J⁺ẋ + (I − J⁺J)u, (n,).
        g_null: g for controls in null(J) (Ju = 0): u + JᵀA⁻¹ẋ, (n,).
        r: The state constraints r(θ) <= 0, (k,).
        ge: The penalty rate g_{n+1}(θ) = Σ φᵢ max(0, rᵢ)².
        Lp: The pose term k_h p(θ).
        excess: The velocity-limit excess A g − b, (2n,) or (0,).
        terms: The running cost's terms (velocity, pose, velocity limit), (3,).
        G: The running cost G*.
        H: The Hamiltonian 𝓗 = G* + ψᵀg + ψ_{n+1} g_{n+1}.
    """

    x: ca.SX
    J: ca.SX
    JJt: ca.SX
    J_pinv: ca.SX
    u_null: ca.SX
    g: ca.SX
    g_null: ca.SX
    r: ca.SX
    ge: ca.SX
    Lp: ca.SX
    excess: ca.SX
    terms: ca.SX
    G: ca.SX
    H: ca.SX


def formulation(pb: ProblemFields, th: ca.SX, u: ca.SX, t: ca.SX, psi: ca.SX, psie: ca.SX) -> Formulation:
    """The problem's symbolic expressions (:class:`Formulation`) in θ, u, t, ψ and ψ_{n+1}."""
    m = pb.m
    x = pb.robot.forward_kinematics(th)
    J = pb.kinematics.jacobian(th)  # the task Jacobian (m, n): ∂f/∂θ, or geometric for a pose task
    JJt = J @ J.T
    # J⁺ = Jᵀ(JJᵀ + λ²I)⁻¹, (n, m); λ = 0 is the exact pseudoinverse. With A = JJᵀ + λ²I = LLᵀ
    # (a written-out m×m Cholesky factor), g = J⁺ẋ + (I − J⁺J)u = u + JᵀA⁻¹(ẋ − Ju) and
    # Pu = u − JᵀA⁻¹Ju: one m×m solve instead of a symbolic solve against n right-hand sides.
    L = cholesky(JJt + pb.damping**2 * ca.SX.eye(m))
    Jp = J.T @ cholesky_solve(L, ca.SX.eye(m))
    Pu = u - J.T @ cholesky_solve(L, J @ u)  # the null-space part of u
    xdot = pb.task.velocity(t)
    g = u + J.T @ cholesky_solve(L, xdot - J @ u)
    # the step's controls lie in null(J) (u = Zᵀv): there Ju = 0 and g = u + JᵀA⁻¹ẋ
    g_null = u + J.T @ cholesky_solve(L, xdot)

    r = state_constraints(pb, th)
    ge = ca.sum1(ca.DM(pb.state_penalty_weights) * ca.fmax(r, 0) ** 2) if r.numel() else ca.SX(0)
    Lp = pb.pose_weight * pb.pose_cost(th)
    excess, terms = running_terms(pb, g, Lp)
    G = terms[0] + terms[1] + terms[2]
    H = G + ca.dot(psi, g) + psie * ge
    return Formulation(x, J, JJt, Jp, Pu, g, g_null, r, ge, Lp, excess, terms, G, H)


def running_terms(pb: ProblemFields, g: ca.SX, Lp: ca.SX) -> tuple[ca.SX, ca.SX]:
    """The rate excess A g − b and the running cost's terms (velocity, pose, velocity limit) at joint
    rates g, with the pose term Lp."""
    if pb.velocity_limits is not None:
        excess = rate_excess(pb.velocity_limits, g)
        Lt = 0.5 * ca.sum1(ca.DM(pb.velocity_penalty_weights) * ca.fmax(excess, 0) ** 2)
    else:
        excess, Lt = ca.SX(0, 1), ca.SX(0)
    return excess, ca.vertcat(0.5 * ca.dot(g, ca.DM(pb.velocity_weight) @ g), Lp, Lt)


def acceleration_penalty(model: ModelFunctions, g, th, u, t, held, limits, K_a) -> ca.Function:
    """``(theta, tau, *controls, t) -> ½ Σ K_a max(0, A q̈ − b)²`` on one interval: q̈ = d/dτ of
    g(θ(τ), u(θ(τ), τ), t + τ) along θ̇ = g, by forward-mode differentiation (as the sampler)."""
    z, tau = ca.SX.sym("z", model.n), ca.SX.sym("tau")
    g_f = ca.Function("g_null", [th, u, t], [g])
    rate = g_f(z, model.control(z, *held, tau / model.h), t + tau)
    qdd = ca.jtimes(rate, ca.vertcat(z, tau), ca.vertcat(rate, 1))
    La = 0.5 * ca.sum1(ca.DM(K_a) * ca.fmax(rate_excess(limits, qdd), 0) ** 2)
    return ca.Function("acceleration_penalty", [z, tau, *held, t], [La])


def rate_excess(limits, g: ca.SX) -> ca.SX:
    """A g − b of the joint rates g (2n,): upper limits, then lower; a joint without a rate limit
    contributes the constant −1 (never violated)."""
    lo, hi = limits
    n = g.numel()
    return ca.vertcat(
        *[g[i] - hi[i] if np.isfinite(hi[i]) else ca.SX(-1.0) for i in range(n)],
        *[lo[i] - g[i] if np.isfinite(lo[i]) else ca.SX(-1.0) for i in range(n)],
    )


def state_constraints(pb: ProblemFields, th: ca.SX) -> ca.SX:
    """r(θ) <= 0, the rows of :attr:`Problem.state_constraint_names <redres.Problem.state_constraint_names>`:
    the joint limits (upper, then lower) and the obstacles' rows (the paper's R² − d², or the
    penetration depth relative to the obstacle scale)."""
    parts = []
    if pb.joint_limits is not None:
        lo, hi = pb.joint_limits
        # A side without a limit (±inf) is the constant -1, always satisfied: no inf in r, and
        # the rows keep the order of Problem.state_constraint_names (upper 1..n, lower 1..n).
        parts += [th[i] - hi[i] if np.isfinite(hi[i]) else ca.SX(-1.0) for i in range(pb.n)]
        parts += [lo[i] - th[i] if np.isfinite(lo[i]) else ca.SX(-1.0) for i in range(pb.n)]
    if pb.obstacle_penalty == "paper":
        parts += [ob.residual(pb.robot, th, pb.capsules) for ob in pb.obstacles]
    else:  # the penetration depth of every pair relative to the problem's obstacle scale
        parts += [ob.penetration(pb.robot, th, pb.capsules) / pb.obstacle_scale for ob in pb.obstacles]
    return ca.vertcat(*parts) if parts else ca.SX(0, 1)


def terminal_cost(
    pb: ProblemFields, joint_rate: Callable[[], ca.Function], control: ca.Function
) -> tuple[ca.Function, ca.Function]:
    r"""D of eqs. 25 and 28 and its gradient, with the joint-rate term of a cycle a controller repeats.

    D = ½ΔθᵀK_fΔθ (the cycle's positions) + ½k_fΔθ_{n+1}² (the state penalty) + ½Δθ̇ᵀK_rΔθ̇ (its
    joint rates: θ̇(t_f) − θ̇(t₀), each g(θ, u(v), t) at the seam's node with the node's control),
    the first for a periodic boundary, the last for ``boundary="periodic"`` only (the paper's
    ``"periodic-positions"`` closes the positions alone; ``joint_rate()`` gives g, built only then).
    """
    n, r = pb.n, pb.n - pb.m
    thf, th0 = ca.SX.sym("theta_f", n), ca.SX.sym("theta_0", n)
    tef, te0 = ca.SX.sym("penalty_state_f"), ca.SX.sym("penalty_state_0")
    vf, v0 = ca.SX.sym("v_f", r), ca.SX.sym("v_0", r)
    d = thf - th0
    Dp = 0.5 * ca.dot(d, ca.DM(pb.periodic_weights) * d) if pb.closes_positions else ca.SX(0)
    if pb.closes_rates:
        g = joint_rate()
        width = control.n_in() - 2  # every control input of the hold at s = 0: the node's own v
        qdf = g(thf, control(thf, *[vf] * width, 0.0), pb.tf)
        qd0 = g(th0, control(th0, *[v0] * width, 0.0), pb.t0)
        Dr = 0.5 * ca.dot(qdf - qd0, ca.DM(pb.rate_periodic_weights) * (qdf - qd0))
    else:
        Dr = ca.SX(0)
    De = 0.5 * pb.state_terminal_weight * (tef - te0) ** 2
    D = ca.Function(
        "terminal_cost",
        [thf, tef, th0, te0, vf, v0],
        [Dp + De + Dr, ca.vertcat(Dp, De, Dr)],
        ["theta_f", "penalty_state_f", "theta_0", "penalty_state_0", "v_f", "v_0"],
        ["D", "terms"],
    )
    D0 = Dp + Dr + 0.5 * pb.state_terminal_weight * tef**2  # θ_{n+1}(t₀) = 0
    dD = ca.Function(
        "terminal_gradient",
        [thf, tef, th0, vf, v0],
        [ca.gradient(D0, x) for x in (thf, tef, th0, vf, v0)],
        ["theta_f", "penalty_state_f", "theta_0", "v_f", "v_0"],
        ["dD_dtheta_f", "dD_dpenalty_state_f", "dD_dtheta_0", "dD_dv_f", "dD_dv_0"],
    )
    return D, dD
