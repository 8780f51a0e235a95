r"""The symbolic model, built once per :class:`~redres.Problem` (Sections 2–3 of the paper).

Every solver calls the CasADi Functions made here; none rebuilds the physics. The Functions
have named inputs and outputs (``theta``, ``u``, ``t``, ``psi``, ...):

====================  ==========================================================  =======
Function              meaning                                                     eq.
====================  ==========================================================  =======
``fk``                end-effector position f(θ)                                  2
``task_error``        x_d(t) − f(θ) (and the orientation error of a pose task)    2
``jacobian``          J(θ), shape (m, n)                                          3
``g``                 joint rate g(θ,u,t) = J⁺ẋ + (I − J⁺J)u                        11
``r``                 state constraints r(θ) <= 0 (joint limits, obstacles)        6–8
``g_e``               penalty rate g_{n+1}(θ) = Σ φᵢ max(0, rᵢ)²                    12
``rate_excess``       A g − b, velocity-limit excess (<= 0 when within limits)     9–10
``G``                 running cost G*(θ,u,t) and its three terms                   15
``D``                 terminal cost D and its two terms                            25, 28
``H``                 Hamiltonian 𝓗                                                16
``costate_rate``      −∂𝓗/∂θ and −∂𝓗/∂θ_{n+1} by autodiff                          19–20
``dHdu``              ∂𝓗/∂u                                                        21
``Z``                 orthonormal null-space basis of J, shape (n−m, n)           23
``project``           P(θ)u = (I − J⁺J)u, the control's null-space part            11
``step``              RK4 over one interval of (θ, θ_{n+1}, running cost)         —
``costate_step``      RK4 of (θ, ψ) backward over one interval                    17, 19
``adjoint_step``      discrete costate recursion of ``step`` (its exact adjoint)   —
``sample_constraints``  r and A g − b at sample instants inside one interval         —
====================  ==========================================================  =======

**Discrete controls.** On interval k the control is the constant ``ū_k = P(θ_k) u_k``: u_k
projected on the null space of J at the interval's start node. The paper's dynamics (eq. 11)
project u anyway at every instant; projecting once per interval removes the components of
u_k along the rows of J(θ_k), which would otherwise leak into the motion inside the interval
(as J turns) and make the discrete problem ill-posed: solvers exploited them to break velocity
limits between nodes. Only ū_k matters, and every Solution stores ū.

``max(0, r)²`` is the paper's ``r² H(r)`` with the Heaviside step H (eq. 13); it is C¹, so
autodiff of it is exact everywhere.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

if TYPE_CHECKING:
    from .problem import Problem

__all__ = ["Model"]

#: Sample points per control interval at which violations are measured.
SAMPLES_PER_INTERVAL = 10


class Model:
    """The CasADi Functions of one problem (see the module docstring for the list).

    Args:
        problem: The problem. Prefer ``problem.model``, which builds once and caches.
    """

    def __init__(self, problem: Problem):
        self.problem = pb = problem
        n, m = pb.n, pb.m
        th = ca.SX.sym("theta", n)
        te = ca.SX.sym("theta_e")
        u = ca.SX.sym("u", n)
        t = ca.SX.sym("t")
        psi = ca.SX.sym("psi", n)
        psie = ca.SX.sym("psi_e")

        x = pb.robot.forward_kinematics(th)
        J = pb._kin[1](th)  # the task Jacobian (m, n): ∂f/∂θ, or geometric for a pose task
        JJt = J @ J.T
        # J⁺ = Jᵀ(JJᵀ + λ²I)⁻¹, (n, m); λ = 0 is the exact pseudoinverse
        Jp = ca.solve(JJt + pb.damping**2 * ca.SX.eye(m), J).T
        P = ca.SX.eye(n) - Jp @ J  # null-space projector
        g = Jp @ pb.task.velocity(t) + P @ u

        r = self._state_constraints(th)
        ge = ca.sum1(ca.DM(pb.phi) * ca.fmax(r, 0) ** 2) if r.numel() else ca.SX(0)
        if pb.velocity_limits is not None:
            lo, hi = pb.velocity_limits
            excess = ca.vertcat(g - hi, lo - g)  # A g − b
            Lt = 0.5 * ca.sum1(ca.DM(pb.K_t) * ca.fmax(excess, 0) ** 2)
        else:
            excess = ca.SX(0, 1)
            Lt = ca.SX(0)
        Lv = 0.5 * ca.dot(g, ca.DM(pb.W) @ g)
        Lp = pb.k_h * pb.pose_cost(th)
        terms = ca.vertcat(Lv, Lp, Lt)
        G = Lv + Lp + Lt
        H = G + ca.dot(psi, g) + psie * ge

        self.fk = ca.Function("fk", [th], [x], ["theta"], ["x"])
        self.task_error = pb._kin[0]
        self.jacobian = ca.Function("jacobian", [th], [J], ["theta"], ["J"])
        self.pinv = ca.Function("pinv", [th], [Jp], ["theta"], ["J_pinv"])
        self.manipulability = ca.Function("manipulability", [th], [ca.det(JJt)], ["theta"], ["det_JJt"])
        self.g = ca.Function("g", [th, u, t], [g], ["theta", "u", "t"], ["g"])
        self.project = ca.Function("project", [th, u], [P @ u], ["theta", "u"], ["u_null"])
        self.r = ca.Function("r", [th], [r], ["theta"], ["r"])
        self.g_e = ca.Function("g_e", [th], [ge], ["theta"], ["g_e"])
        self.rate_excess = ca.Function("rate_excess", [th, u, t], [excess], ["theta", "u", "t"], ["excess"])
        self.G = ca.Function("G", [th, u, t], [G, terms], ["theta", "u", "t"], ["G", "terms"])
        self.H = ca.Function("H", [th, u, psi, psie, t], [H], ["theta", "u", "psi", "psi_e", "t"], ["H"])
        self.costate_rate = ca.Function(
            "costate_rate",
            [th, te, u, psi, psie, t],
            [-ca.gradient(H, th), -ca.gradient(H, te)],
            ["theta", "theta_e", "u", "psi", "psi_e", "t"],
            ["psi_dot", "psi_e_dot"],
        )
        self.dHdu = ca.Function(
            "dHdu", [th, u, psi, psie, t], [ca.gradient(H, u)], ["theta", "u", "psi", "psi_e", "t"], ["dHdu"]
        )
        pivot = _pivot_columns(np.array(ca.Function("J0", [th], [J])(pb.theta0)))
        self.Z = ca.Function("Z", [th], [_null_space_basis(J, n, m, pivot)], ["theta"], ["Z"])
        self.D, self._dD = self._terminal_cost()
        self.step = self._step(th, te, u, t, g, ge, terms)
        self.costate_step = self._costate_step(th, u, psi, psie, t, g)
        self.adjoint_step = self._adjoint_step()
        self.sample_constraints = self._sampler(th, u, t, g)
        self._rollout = self.step.mapaccum("rollout", pb.N, 2)
        self._backward = self.adjoint_step.mapaccum("adjoint", pb.N, 2)
        self._costate_sweep = self.costate_step.mapaccum("costate_sweep", pb.N)
        self._dHdu_nodes = self.dHdu.map(pb.N)
        self._project_nodes = self.project.map(pb.N)

    # -- building blocks -------------------------------------------------------------
    def _state_constraints(self, th: ca.SX) -> ca.SX:
        pb = self.problem
        parts = []
        if pb.joint_limits is not None:
            lo, hi = pb.joint_limits
            parts += [th - hi, lo - th]
        parts += [ob.constraint(pb.robot, th) for ob in pb.obstacles]
        return ca.vertcat(*parts) if parts else ca.SX(0, 1)

    def _terminal_cost(self) -> tuple[ca.Function, ca.Function]:
        pb = self.problem
        thf, th0 = ca.SX.sym("theta_f", pb.n), ca.SX.sym("theta_0", pb.n)
        tef, te0 = ca.SX.sym("theta_e_f"), ca.SX.sym("theta_e_0")
        d = thf - th0
        Dp = 0.5 * ca.dot(d, ca.DM(pb.K_f) * d) if pb.boundary == "periodic" else ca.SX(0)
        De = 0.5 * pb.k_f * (tef - te0) ** 2
        D = ca.Function(
            "D",
            [thf, tef, th0, te0],
            [Dp + De, ca.vertcat(Dp, De)],
            ["theta_f", "theta_e_f", "theta_0", "theta_e_0"],
            ["D", "terms"],
        )
        De0 = 0.5 * pb.k_f * tef**2 + (Dp if pb.boundary == "periodic" else 0)
        dD = ca.Function(
            "dD",
            [thf, tef, th0],
            [ca.gradient(De0, thf), ca.gradient(De0, tef), ca.gradient(De0, th0)],
            ["theta_f", "theta_e_f", "theta_0"],
            ["dD_dtheta_f", "dD_dtheta_e_f", "dD_dtheta_0"],
        )
        return D, dD

    def _step(self, th, te, u, t, g, ge, terms) -> ca.Function:
        pb = self.problem
        z = ca.vertcat(th, te, ca.SX.sym("c", 3))
        rhs = ca.Function("rhs", [z, u, t], [ca.vertcat(g, ge, terms)])
        ub = self.project(th, u)  # the interval's control, in the null space of J(θ_k)
        z1 = _rk4(lambda z_, t_: rhs(z_, ub, t_), ca.vertcat(th, te, ca.SX.zeros(3)), t, pb.h, pb.substeps)
        n = pb.n
        return ca.Function(
            "step",
            [th, te, u, t],
            [z1[:n], z1[n], z1[n + 1 :]],
            ["theta", "theta_e", "u", "t"],
            ["theta_next", "theta_e_next", "cost"],
        )

    def _costate_step(self, th, u, psi, psie, t, g) -> ca.Function:
        """Integrate (θ, ψ) backward from t_{k+1} to t_k along eqs. (17) and (19)."""
        pb = self.problem
        te = ca.SX.sym("theta_e")
        psi_dot = self.costate_rate(th, te, u, psi, psie, t)[0]
        z = ca.vertcat(th, psi)
        rhs = ca.Function("rhs_b", [z, u, psie, t], [ca.vertcat(g, psi_dot)])
        z0 = _rk4(lambda z_, t_: rhs(z_, u, psie, t_), z, t, -pb.h, pb.substeps)
        return ca.Function(
            "costate_step",
            [psi, th, psie, u, t],
            [z0[pb.n :]],
            ["psi_end", "theta_end", "psi_e", "u", "t_end"],
            ["psi_start"],
        )

    def _adjoint_step(self) -> ca.Function:
        r"""One step of the discrete costate recursion of ``step``.

        With the discrete Hamiltonian :math:`S_k = L_k + \lambda_{k+1}^T F_\theta + \lambda_{e}F_e`,
        :math:`\lambda_k = \partial S_k/\partial\theta_k` and
        :math:`\partial Q/\partial u_k = \partial S_k / \partial u_k`.
        """
        pb = self.problem
        th, u = ca.SX.sym("theta", pb.n), ca.SX.sym("u", pb.n)
        te, t = ca.SX.sym("theta_e"), ca.SX.sym("t")
        lam, lame = ca.SX.sym("lam", pb.n), ca.SX.sym("lam_e")
        th1, te1, cost = self.step(th, te, u, t)
        S = ca.sum1(cost) + ca.dot(lam, th1) + lame * te1
        return ca.Function(
            "adjoint_step",
            [lam, lame, th, te, u, t],
            [ca.gradient(S, th), ca.gradient(S, te), ca.gradient(S, u)],
            ["lam_next", "lam_e_next", "theta", "theta_e", "u", "t"],
            ["lam", "lam_e", "dQdu"],
        )

    def _sampler(self, th, u, t, g) -> ca.Function:
        """Constraint values at SAMPLES_PER_INTERVAL equally spaced instants of one interval.

        Outputs ``r`` (state constraints, (n_r, S)) and ``excess`` (A g − b, (2n, S)), the
        interval integrated from its start node with its projected control.
        """
        pb = self.problem
        rhs = ca.Function("rhs_s", [th, u, t], [g])
        hs = pb.h / SAMPLES_PER_INTERVAL
        ub = self.project(th, u)
        z, rs, ex = th, [], []
        for j in range(SAMPLES_PER_INTERVAL):
            rs.append(self.r(z))
            ex.append(self.rate_excess(z, ub, t + j * hs))
            z = _rk4(lambda z_, t_: rhs(z_, ub, t_), z, t + j * hs, hs, pb.substeps)
        return ca.Function(
            "sample_constraints",
            [th, u, t],
            [ca.horzcat(*rs), ca.horzcat(*ex)],
            ["theta", "u", "t"],
            ["r", "excess"],
        )

    # -- numeric helpers used by every solver ---------------------------------------------
    def rollout(self, theta0, U) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Integrate the state equations (17)–(18) over the whole grid.

        Args:
            theta0: θ(t₀) [rad], shape (n,).
            U: Piecewise-constant controls, shape (N, n).

        Returns:
            ``theta`` (N+1, n), ``theta_e`` (N+1,), and the running-cost terms (N, 3) of each
            interval (velocity term, pose term, velocity-limit penalty).
        """
        pb = self.problem
        th, te, c = self._rollout(np.asarray(theta0, float), 0.0, np.asarray(U, float).T, pb.t[:-1][None, :])
        theta = np.vstack([np.asarray(theta0, float), np.array(th).T])
        theta_e = np.concatenate([[0.0], np.array(te).ravel()])
        return theta, theta_e, np.array(c).T

    def cost(self, theta0, U) -> tuple[float, dict[str, float], tuple[np.ndarray, np.ndarray]]:
        """Q* of eq. (14) for the controls U from θ(t₀).

        Returns:
            ``(Q, terms, (theta, theta_e))`` with the terms ``velocity``, ``pose``,
            ``velocity_limit``, ``periodic`` and ``state_penalty``.
        """
        theta, theta_e, c = self.rollout(theta0, U)
        _, dterms = self.D(theta[-1], theta_e[-1], theta[0], 0.0)
        s = c.sum(axis=0)
        dterms = np.array(dterms).ravel()
        terms = {
            "velocity": float(s[0]),
            "pose": float(s[1]),
            "velocity_limit": float(s[2]),
            "state_penalty": float(dterms[1]),
            "periodic": float(dterms[0]),
        }
        return float(sum(terms.values())), terms, (theta, theta_e)

    def gradient(self, theta0, U):
        """Q*(U) and its exact gradient by the discrete costate recursion.

        Args:
            theta0: θ(t₀) [rad], shape (n,).
            U: Controls, shape (N, n).

        Returns:
            ``(Q, dQ/dU (N, n), lam (N+1, n), dQ/dθ(t₀) (n,), terms, (theta, theta_e))``.
            ``lam[k]`` is the discrete costate ∂Q/∂θ_k of the state at node k (with θ(t₀) in
            D held fixed); ``dQ/dθ(t₀)`` adds D's dependence on θ(t₀).
        """
        pb = self.problem
        Q, terms, (theta, theta_e) = self.cost(theta0, U)
        thf = theta[-1]
        dD = self._dD(thf, theta_e[-1], theta[0])
        lamN, lameN, dD0 = dD
        lam, _lame, gu = self._backward(
            lamN,
            lameN,
            theta[-2::-1].T,
            theta_e[-2::-1][None, :],
            np.asarray(U, float)[::-1].T,
            pb.t[-2::-1][None, :],
        )
        lam = np.array(lam).T[::-1]  # lam[k] for k = 0..N-1
        lam = np.vstack([lam, np.array(lamN).ravel()])
        dQdU = np.array(gu).T[::-1]
        return Q, dQdU, lam, lam[0] + np.array(dD0).ravel(), terms, (theta, theta_e)

    def null_controls(self, theta, U) -> np.ndarray:
        """The controls each interval actually uses, ū_k = P(θ_k) u_k, shape (N, n).

        Args:
            theta: Node states, shape (N+1, n) (the last is not used).
            U: Controls, shape (N, n).
        """
        return np.array(self._project_nodes(np.asarray(theta, float)[:-1].T, np.asarray(U, float).T)).T

    def costates(self, theta, theta_e, U):
        r"""The continuous costates and ∂𝓗/∂u of the paper's first stage (steps 2–3 of Section 4.1).

        ψ(t_f), ψ_{n+1}(t_f) come from the boundary conditions (∂D/∂θ_f, eqs. 26 and 29, or
        Table 1's natural ψ(t_f) = 0); eq. (19) is integrated backward over each interval with
        RK4 along the stored states; ψ_{n+1} is constant (eq. 20).

        Args:
            theta: States θ(t_k), shape (N+1, n), from :meth:`rollout`.
            theta_e: θ_{n+1}(t_k), shape (N+1,).
            U: Controls, shape (N, n) (projected per interval as in ``step``).

        Returns:
            ``psi`` (N+1, n), ``psi_e`` (float), ``dHdu`` (N, n) at the nodes t_0..t_{N-1}, and
            ``T_c`` = Σ_k h‖∂𝓗/∂u(t_k)‖² (eq. 31 by the rectangle rule of the control grid).
        """
        pb = self.problem
        ub = self.null_controls(theta, U).T
        psiN, psie, _ = self._dD(theta[-1], theta_e[-1], theta[0])
        psie = float(psie)
        psi = self._costate_sweep(psiN, theta[:0:-1].T, psie, ub[:, ::-1], pb.t[:0:-1][None, :])
        psi = np.vstack([np.array(psi).T[::-1], np.array(psiN).T])
        dHdu = np.array(self._dHdu_nodes(theta[:-1].T, ub, psi[:-1].T, psie, pb.t[:-1][None, :])).T
        return psi, psie, dHdu, float(pb.h * np.sum(dHdu**2))

    def violations(self, theta, U) -> dict[str, float]:
        """Largest violation of each constraint group on a fine grid.

        Each interval is re-integrated from its node ``theta[k]`` with ``U[k]`` and sampled at
        ``SAMPLES_PER_INTERVAL`` instants, plus the final node.

        Returns:
            ``{"joint_limits": ..., "velocity_limits": ..., <obstacle name>: ...}`` [rad, rad/s,
            or the distance measure's units]; 0 means satisfied.
        """
        pb = self.problem
        r, ex = self.sample_constraints.map(pb.N)(theta[:-1].T, np.asarray(U, float).T, pb.t[:-1][None, :])
        r = np.hstack([np.array(r), np.array(self.r(theta[-1]))])
        ex = np.array(ex)
        out: dict[str, float] = {}
        k = 0
        if pb.joint_limits is not None:
            out["joint_limits"] = float(max(0.0, r[: 2 * pb.n].max()))
            k = 2 * pb.n
        for i, ob in enumerate(pb.obstacles):
            out[ob.name] = float(max(0.0, r[k + i].max()))
        if pb.velocity_limits is not None:
            out["velocity_limits"] = float(max(0.0, ex.max()))
        return out


def _rk4(rhs, z, t, h: float, steps: int):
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


def _pivot_columns(J0: np.ndarray) -> np.ndarray:
    """A column order of J whose first m columns are well conditioned at J0 (greedy pivoting)."""
    m, n = J0.shape
    R, order = J0.copy(), list(range(n))
    for k in range(m):
        j = k + int(np.argmax(np.linalg.norm(R[:, order[k:]], axis=0)))
        order[k], order[j] = order[j], order[k]
        q = R[:, order[k]] / max(np.linalg.norm(R[:, order[k]]), 1e-300)
        R = R - np.outer(q, q @ R)
    return np.array(order)


def _null_space_basis(J: ca.SX, n: int, m: int, pivot: np.ndarray) -> ca.SX:
    """Rows spanning the null space of J (Z Jᵀ = 0), orthonormal where J has full rank.

    For n − m = 1 it is the normalized generalized cross product of J's rows (cofactors), smooth
    wherever J has full rank. Otherwise, with the columns reordered by ``pivot`` into
    J = [J_A J_B] (J_A the m columns best conditioned at the problem's θ(t₀)), the columns of
    [−J_A⁻¹J_B; I] are orthonormalized by Gram–Schmidt and put back in joint order; this needs
    J_A to be invertible, which the pivoting ensures near θ(t₀).
    """
    if n - m == 1:
        cof = [(-1) ** i * ca.det(ca.horzcat(J[:, :i], J[:, i + 1 :])) for i in range(n)]
        z = ca.vertcat(*cof)
        return (z / ca.norm_2(z)).T
    Jp = J[:, pivot.tolist()]
    B = ca.vertcat(-ca.solve(Jp[:, :m], Jp[:, m:]), ca.SX.eye(n - m))  # (n, n−m), pivoted order
    B = B[np.argsort(pivot).tolist(), :]  # back to joint order
    rows: list[ca.SX] = []
    for j in range(n - m):
        v = B[:, j]
        for q in rows:
            v = v - ca.dot(q, v) * q
        rows.append(v / ca.norm_2(v))
    return ca.horzcat(*rows).T
