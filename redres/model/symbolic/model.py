r"""The symbolic model, built once per :class:`~redres.Problem` (Sections 2–3 of the paper).

Every solver calls the CasADi Functions made here; none rebuilds the physics. The Functions
have named inputs and outputs (``theta``, ``u``, ``t``, ``psi``, ...):

The *penalty state* is the paper's θ_{n+1} (eq. 12), its costate ψ_{n+1}; Function inputs and
outputs call them ``penalty_state`` and ``penalty_costate``. The paper's one-letter names are
kept as read-only aliases (``model.g``, ``model.G``, ...), shown in the second column.

======================  =======  ====================================================  =======
Function                alias    meaning                                               eq.
======================  =======  ====================================================  =======
``fk``                           end-effector position f(θ)                            2
``task_error``                   x_d(t) − f(θ) (and the orientation error of a pose)   2
``jacobian``                     J(θ), shape (m, n)                                    3
``joint_rate``          ``g``    g(θ,u,t) = J⁺ẋ + (I − J⁺J)u                           11
``state_constraints``   ``r``    r(θ) <= 0 (joint limits, obstacles)                   6–8
``penalty_rate``        ``g_e``  g_{n+1}(θ) = Σ φᵢ max(0, rᵢ)²                         12
``rate_excess``                  A g − b, velocity-limit excess (<= 0 within limits)   9–10
``rate_bounds``                  the same excess of given joint rates q̇                9–10
``running_cost``        ``G``    G*(θ,u,t) and its three terms                         15
``terminal_cost``       ``D``    D and its terms (cycle positions, state, cycle rates)  25, 28
``hamiltonian``         ``H``    𝓗                                                     16
``costate_rate``                 −∂𝓗/∂θ and −∂𝓗/∂θ_{n+1} by autodiff                   19–20
``dH_du``               ``dHdu`` ∂𝓗/∂u                                                 21
``null_basis``          ``Z``    orthonormal rows spanning null(J), (n−m, n)           23
``project``                      P(θ)u = (I − J⁺J)u, the control's null-space part     11
``control``                      u(τ) = Z(θ(τ))ᵀ((1 − s)v_k + s v_{k+1}) in an interval  —
``step``                         RK4 over one interval of (θ, θ_{n+1}, running cost)   —
``costate_step``                 RK4 of (θ, ψ) backward over one interval              17, 19
``adjoint_step``                 discrete costate recursion of ``step`` (its adjoint)  —
``sampler``                      q, q̇ (and q̈) at a time inside an interval             —
======================  =======  ====================================================  =======

Nothing in the model depends on the initial pose θ(t₀): every solve passes it in, so one model
(and one NLP built on it) serves every start pose of stage 2.

**Discrete controls.** The controls are the *null-space coordinates* v_k ∈ ℝⁿ⁻ᵐ at the N + 1
nodes, held to first order in between: on interval k, with s = (τ − t_k)/h,

    u(τ) = Z(θ(τ))ᵀ ((1 − s) v_k + s v_{k+1}),

Z evaluated at every RK4 stage (:data:`null_basis`). The control is continuous, piecewise linear
in v and always in the null space of J(θ(τ)), so nothing of it leaks into the task directions
and no gauge is needed: every v is a distinct motion. Q*(N) converges faster than with controls
held constant at the node (``redres bench``, :func:`redres.convergence_study`). Both solvers
minimize this one discrete Q*(V); :attr:`Solution.u` holds the joint-space node values
u_k = Z(θ_k)ᵀv_k.

``max(0, r)²`` is the paper's ``r² H(r)`` with the Heaviside step H (eq. 13); it is C¹, so
autodiff of it is exact everywhere.
"""

from __future__ import annotations

import threading
from functools import cached_property
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ...exceptions import InvalidOptionError
from .hold import Hold
from .null_space import null_directions, null_space
from .results import Cost, Costates, Gradient, Rollout
from .sampling import Samples, build_sampler, locate, rk4
from .store import StoredModel
from .terms import (
    Formulation,
    acceleration_penalty,
    formulation,
    rate_excess,
    running_terms,
    terminal_cost,
)

if TYPE_CHECKING:
    from .protocols import ProblemFields

__all__ = ["FUNCTION_OPTIONS", "Model"]


class Model(StoredModel):
    """The CasADi Functions of one problem (see the module docstring for the list).

    Args:
        problem: The problem. Prefer ``problem.model``, which builds once and caches. Only the
            fields that shape the formulation are read (never ``theta0``).

    The kinematics (``fk``, ``jacobian``), the hold's ``control``, the null basis and D are built
    here; the other Functions on first use: ``step`` and ``state_constraints`` (every obstacle
    pair's distance, the largest graphs of a work cell: what measures a motion on the whole
    problem after a screened solve needs neither) and those a direct solve does not need
    (``pinv``, ``manipulability``, ``joint_rate``, ``project``, ``rate_excess``,
    ``running_cost``, ``hamiltonian``); ``restored`` says whether the model was made by
    :meth:`restore` (from a saved one).
    """

    def __init__(self, problem: ProblemFields):
        pb = problem
        self.n, self.m, self.N = n, m, _ = pb.n, pb.m, pb.N
        self.redundancy = n - m  # the degrees of redundancy: controls per node
        self.h, self.t = pb.h, pb.t
        self.t0, self.tf = pb.t0, pb.tf
        self._substeps = pb.substeps
        self.closes_rates = pb.closes_rates  # D holds the joint-rate term of the cycle's seam
        self._joint_limited = pb.joint_limits is not None
        self._rate_limited = pb.velocity_limits is not None
        self._obstacle_names = tuple(ob.name for ob in pb.obstacles)
        self._memo: dict = {}
        self._memo_lock = threading.RLock()  # re-entrant: a build may memo its parts
        self.restored = False  # made by restore() from saved Functions, not built here
        th = ca.SX.sym("theta", n)
        te = ca.SX.sym("penalty_state")
        u = ca.SX.sym("u", n)
        t = ca.SX.sym("t")
        psi = ca.SX.sym("psi", n)
        psie = ca.SX.sym("penalty_costate")
        f = formulation(pb, th, u, t, psi, psie)
        self._make_functions(pb, f, th, u, t, psi, psie)
        self._make_controls(pb, f, th, te, u, t)
        # costate_rate, dH_du, costate_step, adjoint_step and sample_constraints (the largest
        # graphs) are built on first use: a direct solve needs none of them.

    def _make_functions(self, pb: ProblemFields, f: Formulation, th, u, t, psi, psie) -> None:
        """The Functions of the formulation's expressions ``f``: those a direct solve needs now, the
        others (``pinv``, ``manipulability``, ``joint_rate``, ``project``, ``rate_excess``,
        ``running_cost``, ``hamiltonian``) as loaders run on first use."""
        n = self.n
        fn = _function  # a ca.Function with common subexpressions eliminated (CSE)
        # built on first use (CSE is most of a Function's build; a direct solve needs none of these)
        later = self.__dict__.setdefault("_loaders", {})
        self.fk = fn("fk", [th], [f.x], ["theta"], ["x"])
        self.task_error = pb.kinematics.error
        self.jacobian = fn("jacobian", [th], [f.J], ["theta"], ["J"])
        later["pinv"] = lambda: fn("pinv", [th], [f.J_pinv], ["theta"], ["J_pinv"])
        later["manipulability"] = lambda: fn("manipulability", [th], [ca.det(f.JJt)], ["theta"], ["det_JJt"])
        later["joint_rate"] = lambda: fn("joint_rate", [th, u, t], [f.g], ["theta", "u", "t"], ["g"])
        later["project"] = lambda: fn("project", [th, u], [f.u_null], ["theta", "u"], ["u_null"])
        later["state_constraints"] = lambda: fn("state_constraints", [th], [f.r], ["theta"], ["r"])
        later["penalty_rate"] = lambda: fn("penalty_rate", [th], [f.ge], ["theta"], ["penalty_rate"])
        later["rate_excess"] = lambda: fn(
            "rate_excess", [th, u, t], [f.excess], ["theta", "u", "t"], ["excess"]
        )
        qd = ca.SX.sym("qd", n)
        self.rate_bounds = fn(
            "rate_bounds",
            [qd],
            [rate_excess(pb.velocity_limits, qd) if pb.velocity_limits is not None else ca.SX(0, 1)],
            ["qd"],
            ["excess"],
        )
        self.acceleration_bounds = fn(
            "acceleration_bounds",
            [qd],
            [rate_excess(pb.acceleration_limits, qd) if pb.acceleration_limits is not None else ca.SX(0, 1)],
            ["qdd"],
            ["excess"],
        )
        later["running_cost"] = lambda: fn(
            "running_cost", [th, u, t], [f.G, f.terms], ["theta", "u", "t"], ["G", "terms"]
        )
        later["hamiltonian"] = lambda: fn(
            "hamiltonian",
            [th, u, psi, psie, t],
            [f.H],
            ["theta", "u", "psi", "penalty_costate", "t"],
            ["H"],
        )

    def _make_controls(self, pb: ProblemFields, f: Formulation, th, te, u, t) -> None:
        """The null basis Z and the control u = Zᵀv of the hold, the terminal cost D and the RK4
        step over one interval."""
        self.null_directions = pb.null_directions if pb.null_directions is not None else null_directions(pb)
        null = null_space(f.J, self.null_directions)
        self.null_basis = _function("null_basis", [th], [null.basis], ["theta"], ["Z"])
        self._hold_kind, self._hold_wrap = pb.hold, pb.closes_rates
        held, s_ = self.hold.symbols(self.redundancy), ca.SX.sym("s")
        self.control = _function(
            "control",
            [th, *held, s_],
            [null.motion(self.hold.value(held, s_))],  # Zᵀv without forming Z
            ["theta", *self.hold.names, "s"],
            ["u"],
        )
        self.terminal_cost, self._terminal_gradient = terminal_cost(pb, lambda: self.joint_rate, self.control)
        limits = (
            None
            if pb.acceleration_limits is None
            else (pb.acceleration_limits, pb.acceleration_penalty_weights)
        )
        terms = running_terms(pb, f.g_null, f.Lp)[1]
        # the largest graph of a work cell (every pair's distance at every RK4 stage): built on first use
        self.__dict__["_loaders"]["step"] = lambda: self._step(th, te, t, f.g_null, f.ge, terms, u, limits)
        self.accelerates = limits is not None  # the running cost holds the acceleration-limit term

    _rollout = cached_property(lambda self: self.step.mapaccum("rollout", self.N, 2))

    @cached_property
    def hold(self) -> Hold:
        """The :class:`~redres.model.symbolic.hold.Hold` of the controls between the nodes."""
        return Hold(self._hold_kind, self.N, wrap=self._hold_wrap)

    _basis_nodes = cached_property(lambda self: self.null_basis.map(self.N + 1))

    @cached_property
    def costate_rate(self) -> ca.Function:
        """−∂𝓗/∂θ and −∂𝓗/∂θ_{n+1} by autodiff (eqs. 19–20); built on first use."""
        th, te, u, psi, psie, t = self._symbols()
        H = self.hamiltonian(th, u, psi, psie, t)
        return _function(
            "costate_rate",
            [th, te, u, psi, psie, t],
            [-ca.gradient(H, th), -ca.gradient(H, te)],
            ["theta", "penalty_state", "u", "psi", "penalty_costate", "t"],
            ["psi_dot", "penalty_costate_dot"],
        )

    @cached_property
    def dH_du(self) -> ca.Function:
        """∂𝓗/∂u (eq. 21); built on first use."""
        th, _, u, psi, psie, t = self._symbols()
        H = self.hamiltonian(th, u, psi, psie, t)
        return _function(
            "dH_du",
            [th, u, psi, psie, t],
            [ca.gradient(H, u)],
            ["theta", "u", "psi", "penalty_costate", "t"],
            ["dH_du"],
        )

    @cached_property
    def costate_step(self) -> ca.Function:
        """RK4 of (θ, ψ) backward over one interval (eqs. 17, 19); built on first use."""
        th, _, u, psi, psie, t = self._symbols()
        return self._costate_step(th, u, psi, psie, t, self.joint_rate(th, u, t))

    @cached_property
    def adjoint_step(self) -> ca.Function:
        """The discrete costate recursion of ``step`` (see :meth:`_adjoint_step`); built on first use."""
        return self._adjoint_step()

    _backward = cached_property(lambda self: self.adjoint_step.mapaccum("adjoint", self.N, 2))

    @cached_property
    def _cycle_gradient(self) -> ca.Function:
        """The gradients of D's two cycle terms (positions, rates) with respect to θ(t_f), θ(t₀),
        v_N and v_0, from :attr:`terminal_cost` (so a restored model builds it too)."""
        n, r = self.n, self.redundancy
        thf, th0, vf, v0 = (
            ca.SX.sym("theta_f", n),
            ca.SX.sym("theta_0", n),
            ca.SX.sym("v_f", r),
            ca.SX.sym("v_0", r),
        )
        terms = self.terminal_cost(thf, 0.0, th0, 0.0, vf, v0)[1]
        out = [ca.gradient(terms[i], x) for i in (0, 2) for x in (thf, th0, vf, v0)]
        return ca.Function("cycle_gradient", [thf, th0, vf, v0], out)

    def _terminal(self, theta, theta_e, V, cycle_scales) -> tuple[np.ndarray, ...]:
        """∂D/∂(θ_f, θ_{n+1}(t_f), θ₀, v_N, v_0) with D's cycle terms scaled by ``cycle_scales``."""
        grads = [
            np.array(g, float).ravel()
            for g in self._terminal_gradient(theta[-1], theta_e[-1], theta[0], V[-1], V[0])
        ]
        sf, sr = _scales(cycle_scales)
        if (sf, sr) != (1.0, 1.0):
            cg = [np.array(g, float).ravel() for g in self._cycle_gradient(theta[-1], theta[0], V[-1], V[0])]
            for i, j in ((0, 0), (2, 1), (3, 2), (4, 3)):  # θ_f, θ₀, v_N, v_0
                grads[i] = grads[i] + (sf - 1.0) * cg[j] + (sr - 1.0) * cg[4 + j]
        return tuple(grads)

    _costate_sweep = cached_property(lambda self: self.costate_step.mapaccum("costate_sweep", self.N))
    _dHdu_nodes = cached_property(lambda self: self.dH_du.map(self.N + 1))

    def _symbols(self) -> tuple[ca.SX, ...]:
        """Fresh symbols θ, θ_{n+1}, u, ψ, ψ_{n+1}, t for the Functions built on first use."""
        n = self.n
        return (
            ca.SX.sym("theta", n),
            ca.SX.sym("penalty_state"),
            ca.SX.sym("u", n),
            ca.SX.sym("psi", n),
            ca.SX.sym("penalty_costate"),
            ca.SX.sym("t"),
        )

    # the paper's symbols, as read-only aliases
    g = property(lambda self: self.joint_rate, doc="Alias of :attr:`joint_rate` (eq. 11).")
    G = property(lambda self: self.running_cost, doc="Alias of :attr:`running_cost` (eq. 15).")
    r = property(lambda self: self.state_constraints, doc="Alias of :attr:`state_constraints`.")
    g_e = property(lambda self: self.penalty_rate, doc="Alias of :attr:`penalty_rate` (eq. 12).")
    D = property(lambda self: self.terminal_cost, doc="Alias of :attr:`terminal_cost` (eqs. 25, 28).")
    H = property(lambda self: self.hamiltonian, doc="Alias of :attr:`hamiltonian` (eq. 16).")
    Z = property(lambda self: self.null_basis, doc="Alias of :attr:`null_basis` (eq. 23).")
    dHdu = property(lambda self: self.dH_du, doc="Alias of :attr:`dH_du` (eq. 21).")

    # -- building blocks -------------------------------------------------------------
    def _held(self, controls: list, t_start: ca.SX, h: float):
        """The hold: τ ↦ u(θ, τ) on [t_start, t_start + h] from an interval's control inputs."""
        return lambda th_, t_: self.control(th_, *controls, (t_ - t_start) / h)

    def _step(self, th, te, t, g, ge, terms, u, accelerations=None) -> ca.Function:
        """RK4 over one interval; ``g`` and ``terms`` are the joint rates and the running cost's terms
        for controls u in null(J). The stages run on the time τ into the interval (numbers), so that
        the hold's s = τ/h is a number at every stage. With ``accelerations`` = (limits, K_a) the
        acceleration-limit penalty ½ Σ K_a max(0, A q̈ − b)² is a fourth term, q̈ = d/dτ g along
        the motion (:func:`acceleration_penalty`)."""
        n, r, h = self.n, self.redundancy, self.h
        held = self.hold.symbols(r)
        rhs = ca.Function("rhs", [th, te, u, t], [ca.vertcat(g, ge, terms)])
        La = None if accelerations is None else acceleration_penalty(self, g, th, u, t, held, *accelerations)
        width = terms.numel() + (La is not None)

        def stage(z_, tau):
            out = rhs(z_[:n], z_[n], self.control(z_[:n], *held, tau / h), t + tau)
            return out if La is None else ca.vertcat(out, La(z_[:n], tau, *held, t))

        z1 = rk4(
            stage,
            ca.vertcat(th, te, ca.SX.zeros(width)),
            0.0,
            h,
            self._substeps,
        )
        return _function(
            "step",
            [th, te, *held, t],
            [z1[:n], z1[n], z1[n + 1 :]],
            ["theta", "penalty_state", *self.hold.names, "t"],
            ["theta_next", "penalty_state_next", "cost"],
        )

    def _costate_step(self, th, u, psi, psie, t, g) -> ca.Function:
        """Integrate (θ, ψ) backward from t_{k+1} to t_k along eqs. (17) and (19)."""
        n, r = self.n, self.redundancy
        te = ca.SX.sym("penalty_state")
        held = self.hold.symbols(r)
        psi_dot = self.costate_rate(th, te, u, psi, psie, t)[0]
        z = ca.vertcat(th, psi)
        rhs = ca.Function("rhs_b", [z, u, psie, t], [ca.vertcat(g, psi_dot)])
        hold = self._held(held, t - self.h, self.h)  # t is the interval's end here
        z0 = rk4(lambda z_, t_: rhs(z_, hold(z_[:n], t_), psie, t_), z, t, -self.h, self._substeps)
        return _function(
            "costate_step",
            [psi, th, psie, *held, t],
            [z0[n:]],
            ["psi_end", "theta_end", "penalty_costate", *self.hold.names, "t_end"],
            ["psi_start"],
        )

    def _adjoint_step(self) -> ca.Function:
        r"""One step of the discrete costate recursion of ``step``.

        With the discrete Hamiltonian :math:`S_k = L_k + \lambda_{k+1}^T F_\theta + \lambda_{e}F_e`,
        :math:`\lambda_k = \partial S_k/\partial\theta_k`; interval k's part of ∂Q/∂v is
        :math:`\partial S_k / \partial v_j` at each node j of its control inputs (the hold's).
        """
        th = ca.SX.sym("theta", self.n)
        held = self.hold.symbols(self.redundancy)
        te, t = ca.SX.sym("penalty_state"), ca.SX.sym("t")
        lam, lame = ca.SX.sym("lam", self.n), ca.SX.sym("lam_penalty")
        th1, te1, cost = self.step(th, te, *held, t)
        S = ca.sum1(cost) + ca.dot(lam, th1) + lame * te1
        return _function(
            "adjoint_step",
            [lam, lame, th, te, *held, t],
            [ca.gradient(S, th), ca.gradient(S, te), *[ca.gradient(S, v) for v in held]],
            ["lam_next", "lam_penalty_next", "theta", "penalty_state", *self.hold.names, "t"],
            ["lam", "lam_penalty", *[f"dQd{name}" for name in self.hold.names]],
        )

    # -- numeric helpers used by every solver ---------------------------------------------
    def _controls(self, V) -> np.ndarray:
        """V as a float array of shape (N+1, n − m), or InvalidOptionError."""
        V = np.asarray(V, float)
        shape = (self.N + 1, self.redundancy)
        if V.size != shape[0] * shape[1] or V.shape not in (shape, (V.size,)):
            raise InvalidOptionError(
                f"controls V must have shape (N+1, n - m) = {shape} (null-space coordinates at the "
                f"nodes), got {V.shape}"
            )
        return V.reshape(shape)

    def rollout(self, theta0, V) -> Rollout:
        """Integrate the state equations (17)–(18) over the whole grid.

        Args:
            theta0: θ(t₀) [rad], shape (n,).
            V: The node controls in null-space coordinates, shape (N+1, n − m).
        """
        theta0, V = np.asarray(theta0, float), self._controls(V)
        th, te, c = self._rollout(theta0, 0.0, *self.hold.of(V), self.t[:-1][None, :])
        return Rollout(
            theta=np.vstack([theta0, np.array(th).T]),
            penalty_state=np.concatenate([[0.0], np.array(te).ravel()]),
            running_cost=np.array(c).T,
        )

    def cost(self, theta0, V, cycle_scales=(1.0, 1.0)) -> Cost:
        """Q* of eq. (14) for the controls V (N+1, n − m) from θ(t₀).

        ``cycle_scales`` (s_f, s_r) scale D's cycle terms, ½s_fΔθᵀK_fΔθ and ½s_rΔθ̇ᵀK_rΔθ̇ (the
        staged solve of :mod:`redres.solvers.cycle`); default (1, 1), the problem's Q*.
        """
        traj = self.rollout(theta0, V)
        theta, theta_e = traj.theta, traj.penalty_state
        V = self._controls(V)
        _, dterms = self.terminal_cost(theta[-1], theta_e[-1], theta[0], 0.0, V[-1], V[0])
        s = traj.running_cost.sum(axis=0)
        sf, sr = _scales(cycle_scales)
        dterms = np.array(dterms).ravel() * np.array([sf, 1.0, sr])
        terms = {
            "velocity": float(s[0]),
            "pose": float(s[1]),
            "velocity_limit": float(s[2]),
            "state_penalty": float(dterms[1]),
            "periodic": float(dterms[0]),
        }
        if self.accelerates:
            terms["acceleration_limit"] = float(s[3])
        if self.closes_rates:
            terms["periodic_rate"] = float(dterms[2])
        return Cost(float(sum(terms.values())), terms, traj)

    def gradient(self, theta0, V, cycle_scales=(1.0, 1.0)) -> Gradient:
        """Q*(V) and its exact gradient by the discrete costate recursion.

        Args:
            theta0: θ(t₀) [rad], shape (n,).
            V: The node controls, shape (N+1, n − m).
            cycle_scales: The scales (s_f, s_r) of D's cycle terms (see :meth:`cost`).
        """
        V = self._controls(V)
        Q, terms, traj = self.cost(theta0, V, cycle_scales)
        theta, theta_e = traj.theta, traj.penalty_state
        lamN, lameN, dD0, dDvf, dDv0 = self._terminal(theta, theta_e, V, cycle_scales)
        lam, _lame, *parts = self._backward(
            lamN,
            lameN,
            theta[-2::-1].T,
            theta_e[-2::-1][None, :],
            *self.hold.of(V, reverse=True),
            self.t[-2::-1][None, :],
        )
        lam = np.vstack([np.array(lam).T[::-1], np.array(lamN).ravel()])  # λ_0 .. λ_N
        dQdV = self.hold.gather([np.array(g).T for g in parts], reverse=True)
        dQdV[-1] += np.array(dDvf).ravel()
        dQdV[0] += np.array(dDv0).ravel()
        return Gradient(Q, dQdV, lam, lam[0] + np.array(dD0).ravel(), terms, traj)

    def joint_controls(self, theta, V) -> np.ndarray:
        """The joint-space controls at the nodes, u_k = Z(θ_k)ᵀ v_k [rad/s], shape (N+1, n).

        Args:
            theta: Node states, shape (N+1, n).
            V: Node controls, shape (N+1, n − m).
        """
        return np.einsum("rkn,kr->kn", self._bases(theta), self._controls(V))

    def jacobians(self, theta) -> np.ndarray:
        """The task Jacobians J(θ_k) at poses ``theta`` (K, n), shape (K, m, n) (one mapped call)."""
        theta = np.atleast_2d(np.asarray(theta, float))
        K = theta.shape[0]
        J = self.memo(("jacobian_map", K), lambda: self.jacobian.map(K))  # built once per K
        return np.moveaxis(np.array(J(theta.T)).reshape(self.m, K, self.n), 1, 0)

    def _bases(self, theta) -> np.ndarray:
        """Z(θ_k) at the N+1 nodes, shape (n − m, N+1, n)."""
        Z = np.array(self._basis_nodes(np.asarray(theta, float).T))  # (r, n·(N+1))
        return Z.reshape(self.redundancy, self.N + 1, self.n)

    def costates(self, theta, penalty_state, V, cycle_scales=(1.0, 1.0)) -> Costates:
        r"""The continuous costates and ∂𝓗/∂v of the paper's first stage (steps 2–3 of Section 4.1).

        ψ(t_f), ψ_{n+1}(t_f) come from the boundary conditions (∂D/∂θ_f, eqs. 26 and 29, or
        Table 1's natural ψ(t_f) = 0); eq. (19) is integrated backward over each interval with
        RK4 along the stored states; ψ_{n+1} is constant (eq. 20). ∂𝓗/∂v_k = Z(θ_k) ∂𝓗/∂u at the
        nodes; T_c = Σ_k h w_k ‖∂𝓗/∂v_k‖² (eq. 31 by the trapezoid rule, w = ½ at the ends).

        Args:
            theta: States θ(t_k), shape (N+1, n), from :meth:`rollout`.
            penalty_state: θ_{n+1}(t_k), shape (N+1,).
            V: Node controls, shape (N+1, n − m).
            cycle_scales: The scales (s_f, s_r) of D's cycle terms (see :meth:`cost`).
        """
        V = self._controls(V)
        psiN, psie_f, _, dDvf, dDv0 = self._terminal(theta, penalty_state, V, cycle_scales)
        psie = float(psie_f[0])
        intervals = self.hold.of(V, reverse=True)
        psi = self._costate_sweep(psiN, theta[:0:-1].T, psie, *intervals, self.t[:0:-1][None, :])
        psi = np.vstack([np.array(psi).T[::-1], np.array(psiN).T])
        U = self.joint_controls(theta, V)
        dHdu = np.array(self._dHdu_nodes(theta.T, U.T, psi.T, psie, self.t[None, :])).T
        dHdv = np.einsum("rkn,kn->kr", self._bases(theta), dHdu)
        # D's own dependence on the seam's controls (a cycle that closes its rates), per unit of h w_k
        dHdv[-1] += np.array(dDvf).ravel() / (self.h * self.node_weights[-1])
        dHdv[0] += np.array(dDv0).ravel() / (self.h * self.node_weights[0])
        return Costates(psi, psie, dHdv, float(self.h * np.sum(self.node_weights[:, None] * dHdv**2)))

    def sampler(
        self, substeps: int | None = None, accelerations: bool = False, jerk: bool = False
    ) -> ca.Function:
        """The Function sampling one interval (:func:`~redres.model.symbolic.sampling.build_sampler`),
        built once per (``substeps``, ``accelerations``, ``jerk``); ``substeps`` defaults to the
        problem's."""
        key = self._sampler_key(substeps, accelerations, jerk)
        return self.memo(key, lambda: build_sampler(self, *key[1:]))

    def _sampler_key(self, substeps: int | None, accelerations: bool, jerk: bool) -> tuple:
        """The memo key of a sampler: ``("sampler", substeps, accelerations, jerk)``."""
        return ("sampler", self._substeps if substeps is None else substeps, bool(accelerations), bool(jerk))

    def sample(
        self,
        theta,
        V,
        times,
        substeps: int | None = None,
        accelerations: bool = False,
        jerk: bool = False,
    ) -> Samples:
        """The motion (node states ``theta``, node controls ``V``) at any times in [t₀, t_f].

        Each sample is integrated from the start node of its interval with the interval's held
        control (:mod:`redres.model.symbolic.sampling`), never interpolated between nodes.

        Args:
            theta: Node states θ(t_k) [rad], shape (N+1, n).
            V: Node controls in null-space coordinates, shape (N+1, n − m).
            times: Sample times [s], shape (K,), in [t₀, t_f].
            substeps: RK4 steps from the node to each sample; default the problem's (the
                samples at node times are then the nodes).
            accelerations: Also q̈ (by forward-mode differentiation along the motion).
            jerk: Also the jerk d³q/dt³ (differentiating q̈ along the motion once more; with
                ``accelerations``).

        Returns:
            The :class:`~redres.model.symbolic.sampling.Samples`.
        """
        theta, V = np.asarray(theta, float), self._controls(V)
        times = np.asarray(times, float).reshape(-1)
        k, tau = locate(self.t, times)
        jerk = bool(jerk and accelerations)
        key = self._sampler_key(substeps, accelerations, jerk)
        f = self.numeric(key, lambda: build_sampler(self, *key[1:])).map(times.size)
        controls = [V[idx[k]].T for idx in self.hold.indices()]  # each sample's interval's inputs
        out = f(theta[k].T, *controls, self.t[k][None, :], tau[None, :])
        out = [np.array(o, float).T.reshape(times.size, self.n) for o in out]
        return Samples(times, k, out[0], out[1], out[2] if accelerations else None, out[3] if jerk else None)

    @property
    def node_weights(self) -> np.ndarray:
        """Trapezoid weights of the N+1 nodes (½ at both ends, 1 inside), shape (N+1,)."""
        w = np.ones(self.N + 1)
        w[[0, -1]] = 0.5
        return w


#: Options of every SX Function of the model: common subexpression elimination (the kinematics
#: appear in J, in the pose cost and in the null basis at every RK4 stage; CSE evaluates them once).
FUNCTION_OPTIONS: dict = {"cse": True}


def _scales(cycle_scales) -> tuple[float, float]:
    """``(s_f, s_r)`` as floats, or InvalidOptionError."""
    s = np.asarray(cycle_scales, float).ravel()
    if s.size != 2 or not np.all(np.isfinite(s)) or np.any(s < 0):
        raise InvalidOptionError(f"cycle_scales must be two finite numbers >= 0, got {cycle_scales!r}")
    return float(s[0]), float(s[1])


def _function(name: str, inputs, outputs, names_in, names_out) -> ca.Function:
    return ca.Function(name, inputs, outputs, names_in, names_out, FUNCTION_OPTIONS)
