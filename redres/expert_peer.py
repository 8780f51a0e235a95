r"""A benchmark peer: the global redundancy-resolution problem written by hand, as a CasADi expert would.

Nothing of redres's :class:`~redres.Model`, kinematics or compiled kernels is used. The peer reads a
:class:`~redres.Problem`'s public numbers (task, weights, limits, obstacles, grid) and writes the
same continuous optimal-control problem with

- **its own Franka Panda kinematics**: the modified (Craig) DH parameters of
  :func:`redres.examples.panda` written out below, the flange 0.107 m along the last z axis, and
  the geometric Jacobian J = [J_p; J_ω] from the joint axes z_i and origins o_i
  (J_p[:, i] = z_i × (p − o_i), J_ω[:, i] = z_i);
- **plain multiple shooting**: node states θ_k ∈ ℝⁿ and θ_{n+1,k} (k = 0..N), controls u_k ∈ ℝⁿ
  in joint space, constant on interval k, one RK4 step per interval of (θ, θ_{n+1}, running
  cost); θ₀ and θ_{n+1,0} = 0 fixed by equal bounds;
- the cost Q* = D + Σ_k ∫ G* dt with G* = ½θ̇ᵀWθ̇ + k_h p(θ) + ½ Σ K_t,i max(0, (A θ̇ − b)_i)²,
  θ̇_{n+1} = Σ φ_i max(0, r_i(θ))² (joint limits and sphere obstacles: panda_problem() has one,
  against the elbow), p(θ) = 1/√max(det(J_p J_pᵀ), 1e-12) (the position rows, as redres's default
  pose cost for both Panda problems) and D = ½ΔθᵀK_fΔθ + ½k_f θ_{n+1}(t_f)² (periodic) or
  ½k_f θ_{n+1}(t_f)²;
- a CasADi **SX interval step mapped in an MX graph** (``Function.map(N)``), IPOPT with the exact
  Hessian and redres's :data:`~redres.direct.DEFAULT_IPOPT` tolerances.

**Formulations** (:data:`FORMULATIONS`; the task error is e = x_d(t) − f(θ) and, for a pose task,
the orientation error ½ vee(R_d Rᵀ − R R_dᵀ)):

- ``"tracking"`` (default): the control is the joint rate at the node, θ̇(t_k) = u_k, imposed by
  the node equalities **J(θ_k)u_k = ẋ_d(t_k)**; inside the interval the rate keeps the task,
  θ̇ = u_k + J⁺(θ)(ẋ_d(t) − J(θ)u_k) with J⁺ = Jᵀ(JJᵀ)⁻¹ (``ca.solve``). The task holds to the
  RK4 error (O(h⁴), 2e-5 m at N = 16).
- ``"chord"``: θ̇ = u_k exactly, the task as node equalities e(θ_k, t_k) = 0, k = 1..N. θ(t) is the
  piecewise-linear interpolant of poses on the self-motion manifolds; RK4 integrates θ exactly
  and the running cost by Simpson's rule along the chord. The chords cut the corners: Q*(N)
  approaches the limit from below with order 2.
- ``"null"``: the rate of ``"tracking"`` with J(θ_k)u_k = 0 (u_k the null-space part, the form
  θ̇ = J⁺ẋ_d + (I − J⁺J)u_k with the node equality that removes the m flat directions of u_k).
- ``"chord+velocity"``: θ̇ = u_k with both node equalities, for the record. With
  θ_{k+1} = θ_k + h u_k and e(θ_{k+1}, t_{k+1}) = 0, J(θ_k)u_k = ẋ_d(t_k) adds m conditions per
  interval; expanding f(θ_k + h u_k) = x_d(t_{k+1}) then forces D²f[u_k, u_k] = ẍ_d, i.e. Jθ̈ = 0:
  another continuous problem. IPOPT fails on panda_problem() (iteration limit, or locally
  infeasible) and refuses panda_pose_problem() (2m = 12 equalities for n = 7 controls per interval).

**Why the continuous problem is redres's.** redres moves θ̇ = J⁺ẋ_d + (I − J⁺J)u, so its motions
are exactly the curves on the self-motion manifolds, f(θ(t)) = x_d(t) for all t, with the cost
of θ̇. The first three formulations have the same dynamics and cost in the limit (the rate is
θ̇ = J⁺ẋ_d + (I − J⁺J)u_k, or the chord rate between manifold points), so their Q*(N) share
redres's limit: measured agreement 1e-12 relative (Richardson of orders 2 and 4 from
N = 160, 320, 640) on both Panda problems, see ``EXPERT_NOTES.md``.

**Start.** The NLP starts from the pseudoinverse motion: u_k = J⁺(θ_k)ẋ_d(t_k) integrated by
the step (``"tracking"``; ``"null"``: u_k = 0, the pseudoinverse motion itself), or the resolved-rate step
θ_k + h J⁺ẋ_d projected back onto the task by minimum-norm Newton steps with u_k the chord rates
(``"chord"``); θ_{n+1} rolled out (``guess="zeros"``: θ_k = θ₀, u_k = 0).

**Compiled mode.** The whole NLP (f, g, ∇f, ∂g/∂w and the Lagrangian Hessian that IPOPT asks
for) is generated once as C by ``nlpsol(...).generate_dependencies`` and compiled with
``gcc -O1 -fPIC -shared`` into ``cache_dir``, under a key of every number that enters the NLP;
later runs load the library with ``nlpsol(name, "ipopt", "<library>.so")`` (no symbolic NLP
graph; the SX step is still built, for the start and for Q*).

Run ``python -m redres.expert_peer panda --N 15 [--compiled --cache-dir DIR]`` for one timed solve
in a fresh process (a JSON line), ``--redres`` to time :func:`redres.solve_direct` the same way,
and ``--bench MODE@N,...`` for alternating fresh-process runs (see :func:`benchmark`).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .direct import DEFAULT_IPOPT
from .obstacles import SphereObstacle
from .problem import Problem
from .tasks import Circle, PoseTask

__all__ = [
    "FORMULATIONS",
    "PANDA_A",
    "PANDA_ALPHA",
    "PANDA_D",
    "PANDA_FLANGE",
    "PEER_VERSION",
    "ExpertNLP",
    "PandaKinematics",
    "benchmark",
    "build_expert",
    "expert_convergence",
    "expert_solve",
    "geometric_jacobian",
    "main",
    "panda_chain",
]

#: Bumped whenever the NLP written here changes (part of the compiled library's key).
PEER_VERSION = 1

# The Franka Emika Panda, modified (Craig) DH: T_i = Rx(α_i) Tx(a_i) Rz(θ_i) Tz(d_i) [m, rad].
PANDA_A = (0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)
PANDA_D = (0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)
PANDA_ALPHA = (0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2)
#: The flange, along the last z axis [m].
PANDA_FLANGE = 0.107

#: gcc flags of the compiled NLP (part of the key).
COMPILE_FLAGS = ("-O1", "-fPIC", "-shared")

#: Largest |x_d − f| (and orientation error) accepted at a start pose before the peer's own
#: projection [m, rad]; the problem's start pose is on the task to ~1e-13.
START_TOLERANCE = 1e-6


# -- kinematics ------------------------------------------------------------------------------------
def panda_chain(theta: ca.SX) -> tuple[list[ca.SX], list[ca.SX], ca.SX, ca.SX]:
    """The Panda's joint frames and flange pose, written out for symbols.

    Args:
        theta: Joint angles [rad], SX of shape (7,).

    Returns:
        ``(origins, axes, p, R)``: the joint origins o_1..o_7 (each (3,) [m], joint i's frame
        origin on its axis), the joint axes z_1..z_7 (each (3,), unit), the flange position p
        (3,) [m] and orientation R (3, 3), all in the base frame.
    """
    R = ca.SX.eye(3)
    p = ca.SX.zeros(3)
    origins, axes = [], []
    for i, (a, d, alpha) in enumerate(zip(PANDA_A, PANDA_D, PANDA_ALPHA, strict=True)):
        c, s = np.cos(alpha), np.sin(alpha)
        Rx = ca.DM([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
        cq, sq = ca.cos(theta[i]), ca.sin(theta[i])
        Rz = ca.vertcat(ca.horzcat(cq, -sq, 0), ca.horzcat(sq, cq, 0), ca.horzcat(0, 0, 1))
        p = p + a * R[:, 0]  # Tx(a) after Rx(α): along the previous x axis
        R = R @ Rx @ Rz
        p = p + d * R[:, 2]  # Tz(d) after Rz(θ): along the new z axis
        origins.append(p)
        axes.append(R[:, 2])
    return origins, axes, p + PANDA_FLANGE * R[:, 2], R


class PandaKinematics:
    """The Panda's kinematics as CasADi Functions of θ (7,), built once.

    Attributes:
        points: ``theta -> (joint1, ..., joint7, ee)``, each (3,) [m] in the base frame.
        fk: ``theta -> p`` (3,) [m], the flange position.
        rotation: ``theta -> R`` (3, 3), the flange orientation.
        jacobian: ``theta -> J`` (6, 7), the geometric Jacobian [J_p; J_ω] (ω = J_ω θ̇, base frame).
    """

    n = 7

    def __init__(self):
        th = ca.SX.sym("theta", self.n)
        origins, axes, p, R = panda_chain(th)
        names = [f"joint{i + 1}" for i in range(self.n)] + ["ee"]
        self.points = ca.Function("points", [th], [*origins, p], ["theta"], names)
        self.fk = ca.Function("fk", [th], [p], ["theta"], ["p"])
        self.rotation = ca.Function("rotation", [th], [R], ["theta"], ["R"])
        self.jacobian = ca.Function(
            "jacobian", [th], [geometric_jacobian(origins, axes, p)], ["theta"], ["J"]
        )


def geometric_jacobian(origins: Sequence[ca.SX], axes: Sequence[ca.SX], p: ca.SX) -> ca.SX:
    """[J_p; J_ω] (6, n) of point p of a revolute chain from its joint origins and axes (base frame)."""
    return ca.horzcat(*[ca.vertcat(ca.cross(z, p - o), z) for o, z in zip(origins, axes, strict=True)])


def point_of(name: str, origins: Sequence[ca.SX], p: ca.SX) -> ca.SX:
    """The chain point ``name``: ``joint{i}`` (joint i's origin), ``link{i}_end`` (joint i+1's origin,
    the flange for the last link) or ``ee`` (the flange), shape (3,) [m]."""
    n = len(origins)
    points = {f"joint{i + 1}": origins[i] for i in range(n)} | {"ee": p}
    points |= {f"link{i + 1}_end": origins[i + 1] if i + 1 < n else p for i in range(n)}
    if name not in points:
        raise NotImplementedError(f"expert peer: no point {name!r} on the Panda ({', '.join(points)})")
    return points[name]


def vee(S: ca.SX) -> ca.SX:
    """The vector (3,) of a skew-symmetric 3×3 matrix."""
    return ca.vertcat(S[2, 1], S[0, 2], S[1, 0])


# -- the task --------------------------------------------------------------------------------------
def _circle(task: Circle, t: ca.SX) -> ca.SX:
    """x_d(t) of a :class:`~redres.Circle` rebuilt from its parameters (its plane as Circle spans it)."""
    c = np.asarray(task.center, float)
    if c.size == 2:
        e1, e2 = np.array([1.0, 0.0]), np.array([0.0, 1.0])
    else:
        nv = np.asarray(task.normal, float)
        ref = np.array([1.0, 0.0, 0.0]) if abs(nv[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        e1 = ref - (ref @ nv) * nv
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(nv, e1)
    sign = -1.0 if task.clockwise else 1.0
    a = task.start_angle + sign * 2 * np.pi * t / task.period
    return ca.DM(c) + task.radius * (ca.cos(a) * ca.DM(e1) + ca.sin(a) * ca.DM(e2))


def _task_functions(problem: Problem) -> tuple[ca.Function, ca.Function | None]:
    """``t -> x_d`` (3,) and, for a pose task, ``t -> R_d`` (3, 3), checked against the problem's task."""
    task = problem.task
    translation = task.translation if isinstance(task, PoseTask) else task
    t = ca.SX.sym("t")
    x = _circle(translation, t) if isinstance(translation, Circle) else ca.SX(translation.position(t))
    xd = ca.Function("x_d", [t], [x], ["t"], ["x_d"])
    ts = np.linspace(problem.t0, problem.tf, 7)
    gap = np.abs(np.array(xd.map(ts.size)(ts[None, :])).T - task.position(ts)).max()
    if gap > 1e-12:
        raise NotImplementedError(
            f"expert peer: its rebuilt task position differs from the problem's by {gap:.3g}"
        )
    if not task.has_orientation:
        return xd, None
    Rd = ca.Function("R_d", [t], [ca.SX(task.rotation(t))], ["t"], ["R_d"])
    return xd, Rd


# -- the NLP -----------------------------------------------------------------------------------------
#: The peer's formulations (see the module docstring): ``"tracking"`` (the default: θ̇ = u_k + J⁺(ẋ_d −
#: J u_k), node equalities J(θ_k)u_k = ẋ_d(t_k)), ``"chord"`` (θ̇ = u_k, node task equalities),
#: ``"null"`` (the same rate, J(θ_k)u_k = 0: u_k the null-space part) and, for the record,
#: ``"chord+velocity"`` (both node equalities with θ̇ = u_k: over-determined).
FORMULATIONS = ("tracking", "chord", "null", "chord+velocity")


@dataclass(frozen=True, eq=False)
class _Spec:
    """The symbolic pieces of one problem on one grid (nothing here depends on θ(t₀))."""

    n: int
    m: int
    N: int
    t: np.ndarray
    formulation: str
    step: ca.Function  # (theta, penalty_state, u, t) -> (theta_next, penalty_state_next, cost (3,))
    error: ca.Function  # (theta, t) -> e (m,)
    jacobian: ca.Function  # theta -> J (m, n), the task Jacobian
    velocity_error: ca.Function  # (theta, u, t) -> J(θ)u − ẋ_d(t) (m,)
    terminal: ca.Function  # (theta_f, penalty_state_f, theta_0) -> (D, terms (2,))
    xdot: ca.Function  # t -> ẋ_d (m,), the task rate (twist for a pose task)
    key: str


def _spec(problem: Problem, N: int, formulation: str = "tracking") -> _Spec:
    """The peer's interval step, node equalities, terminal cost and the key of every number they hold."""
    pb = problem
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {FORMULATIONS}, got {formulation!r}")
    if pb.n != 7 or pb.robot.dim != 3:
        raise NotImplementedError("expert peer: written for the Franka Panda (n = 7, spatial)")
    if pb.damping != 0:
        raise NotImplementedError("expert peer: the damped pseudoinverse (damping > 0) changes the problem")
    kin = PandaKinematics()
    rng = np.random.default_rng(0)
    probe = rng.uniform(-2, 2, (5, 7))
    fk_gap = max(np.abs(np.array(kin.fk(q)).ravel() - pb.robot.forward_kinematics(q)).max() for q in probe)
    if fk_gap > 1e-12:
        raise NotImplementedError(
            f"expert peer: the problem's robot is not the Panda (FK differs by {fk_gap:.3g})"
        )
    n, N = 7, int(N)
    h = (pb.tf - pb.t0) / N
    xd, Rd = _task_functions(pb)
    m = 6 if Rd is not None else 3

    th, te, u, t = ca.SX.sym("theta", n), ca.SX.sym("penalty_state"), ca.SX.sym("u", n), ca.SX.sym("t")
    origins, axes, p, R = panda_chain(th)
    J6 = geometric_jacobian(origins, axes, p)
    Jp = J6[:3, :]
    pose = 1.0 / ca.sqrt(ca.fmax(ca.det(Jp @ Jp.T), 1e-12))
    pose_fn = ca.Function("p", [th], [pose])
    pose_gap = max(
        abs(float(pose_fn(q)) - float(pb.pose_cost(q))) / abs(float(pb.pose_cost(q))) for q in probe
    )
    if pose_gap > 1e-9:
        raise NotImplementedError(
            "expert peer: the problem's pose cost is not the inverse manipulability "
            f"(differs by {pose_gap:.3g})"
        )

    # the task: e = x_d − f (and ½ vee(R_d Rᵀ − R R_dᵀ)), its Jacobian and its rate ẋ_d
    e = xd(t) - p
    J = Jp
    if Rd is not None:
        S = Rd(t) @ R.T
        e = ca.vertcat(e, 0.5 * vee(S - S.T))
        J = J6
    xdot = ca.jacobian(xd(t), t)
    if Rd is not None:  # ω_d with [ω_d]× = Ṙ_d R_dᵀ (base frame)
        Rt = Rd(t)
        xdot = ca.vertcat(xdot, vee(ca.reshape(ca.jacobian(ca.vec(Rt), t), 3, 3) @ Rt.T))
    error = ca.Function("task_error", [th, t], [e], ["theta", "t"], ["e"], {"cse": True})
    jac = ca.Function("task_jacobian", [th], [J], ["theta"], ["J"], {"cse": True})
    xdot_fn = ca.Function("xdot", [t], [xdot], ["t"], ["xdot"])
    target = 0 if formulation == "null" else xdot  # the task rate, or 0 for the null part
    velocity_error = ca.Function(
        "velocity_error", [th, u, t], [J @ u - target], ["theta", "u", "t"], ["dv"], {"cse": True}
    )

    # the joint rate: the control itself, or the control corrected onto the task's rate
    g = u if formulation.startswith("chord") else u + J.T @ ca.solve(J @ J.T, xdot - J @ u)

    # state constraints r(θ) <= 0: upper joint limits, lower joint limits, then obstacles
    r: list[ca.SX] = []
    key: dict[str, Any] = {
        "version": PEER_VERSION,
        "casadi": ca.__version__,
        "formulation": formulation,
        "N": N,
        "t0": pb.t0,
        "tf": pb.tf,
    }
    if pb.joint_limits is not None:
        lo, hi = pb.joint_limits
        r += [th[i] - hi[i] if np.isfinite(hi[i]) else ca.SX(-1.0) for i in range(n)]
        r += [lo[i] - th[i] if np.isfinite(lo[i]) else ca.SX(-1.0) for i in range(n)]
        key["joint_limits"] = [lo.tolist(), hi.tolist()]
    key["obstacles"] = []
    for ob in pb.obstacles:
        if not isinstance(ob, SphereObstacle):
            raise NotImplementedError(f"expert peer: only sphere obstacles, got {type(ob).__name__}")
        d = point_of(ob.point, origins, p) - ca.DM(ob.center)
        r.append(ob.radius**2 - ca.dot(d, d))
        key["obstacles"].append([np.asarray(ob.center).tolist(), ob.radius, ob.point])
    phi = np.asarray(pb.state_penalty_weights, float)
    ge = ca.sum1(ca.DM(phi) * ca.fmax(ca.vertcat(*r), 0) ** 2) if r else ca.SX(0)

    W = np.asarray(pb.velocity_weight, float)
    Lv = 0.5 * ca.dot(g, ca.DM(W) @ g)
    Lp = pb.pose_weight * pose
    if pb.velocity_limits is not None:
        vlo, vhi = pb.velocity_limits
        excess = ca.vertcat(
            *[g[i] - vhi[i] if np.isfinite(vhi[i]) else ca.SX(-1.0) for i in range(n)],
            *[vlo[i] - g[i] if np.isfinite(vlo[i]) else ca.SX(-1.0) for i in range(n)],
        )
        Lt = 0.5 * ca.sum1(ca.DM(np.asarray(pb.velocity_penalty_weights, float)) * ca.fmax(excess, 0) ** 2)
        key["velocity_limits"] = [vlo.tolist(), vhi.tolist()]
    else:
        Lt = ca.SX(0)
    key |= {
        "W": W.tolist(),
        "k_h": pb.pose_weight,
        "phi": phi.tolist(),
        "K_t": np.asarray(pb.velocity_penalty_weights, float).tolist(),
        "K_f": np.asarray(pb.periodic_weights, float).tolist(),
        "k_f": pb.state_terminal_weight,
        "boundary": pb.boundary,
    }

    # θ̇ = g, θ̇_{n+1} = g_{n+1}(θ), ċ = (½gᵀWg, k_h p(θ), velocity-limit penalty); RK4, one step
    rhs = ca.Function("rhs", [th, u, t], [g, ge, ca.vertcat(Lv, Lp, Lt)])

    def f(z: ca.SX, tau: ca.SX) -> ca.SX:
        return ca.vertcat(*rhs(z[:n], u, tau))

    z0 = ca.vertcat(th, te, ca.SX.zeros(3))
    k1 = f(z0, t)
    k2 = f(z0 + h / 2 * k1, t + h / 2)
    k3 = f(z0 + h / 2 * k2, t + h / 2)
    k4 = f(z0 + h * k3, t + h)
    z1 = z0 + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    step = ca.Function(
        "expert_step",
        [th, te, u, t],
        [z1[:n], z1[n], z1[n + 1 :]],
        ["theta", "penalty_state", "u", "t"],
        ["theta_next", "penalty_state_next", "cost"],
        {"cse": True},
    )

    thf, tef, th0 = ca.SX.sym("theta_f", n), ca.SX.sym("penalty_state_f"), ca.SX.sym("theta_0", n)
    dth = thf - th0
    Dp = (
        0.5 * ca.dot(dth, ca.DM(np.asarray(pb.periodic_weights, float)) * dth)
        if pb.boundary == "periodic"
        else ca.SX(0)
    )
    De = 0.5 * pb.state_terminal_weight * tef**2
    terminal = ca.Function(
        "terminal",
        [thf, tef, th0],
        [Dp + De, ca.vertcat(Dp, De)],
        ["theta_f", "penalty_state_f", "theta_0"],
        ["D", "terms"],
    )
    tk = np.linspace(pb.t0, pb.tf, N + 1)
    # the task enters the NLP through x_d, ẋ_d (and R_d) at the nodes and RK4 stages: sample
    # them on the grid of half steps
    ts = np.linspace(pb.t0, pb.tf, 2 * N + 1)
    key["x_d"] = np.array(xd.map(ts.size)(ts[None, :])).ravel().tolist()
    key["xdot_d"] = np.array(xdot_fn.map(ts.size)(ts[None, :])).ravel().tolist()
    if Rd is not None:
        key["R_d"] = np.array(Rd.map(ts.size)(ts[None, :])).ravel().tolist()
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
    return _Spec(n, m, N, tk, formulation, step, error, jac, velocity_error, terminal, xdot_fn, digest)


@dataclass(frozen=True, eq=False)
class ExpertNLP:
    """The peer's NLP for one problem and grid.

    Attributes:
        spec: Its symbolic pieces.
        solver: The IPOPT ``nlpsol`` Function (interpreted, or loaded from the compiled library).
        lbg, ubg: Bounds of ``g`` (all equalities: zero).
        compiled: Whether ``solver`` runs the compiled library.
        library: The library's path (compiled only).
        build_time: Seconds spent building this object (the symbolic NLP and ``nlpsol``, or loading
            the library) in this process, code generation and compiling excluded.
        compile_time: Seconds spent generating and compiling the library in this process (0 when it
            was cached).
        compile_time_once: What compiling the library took when it was made (from its metadata).
    """

    spec: _Spec
    solver: ca.Function
    lbg: np.ndarray
    ubg: np.ndarray
    compiled: bool
    library: Path | None
    build_time: float
    compile_time: float
    compile_time_once: float

    def pack(self, theta: np.ndarray, penalty_state: np.ndarray, u: np.ndarray) -> np.ndarray:
        """w from θ (N+1, n), θ_{n+1} (N+1,) and u (N, n) (the order of ``veccat(Θ, Θ_e, U)``)."""
        return np.concatenate(
            [np.asarray(theta).ravel(), np.asarray(penalty_state).ravel(), np.asarray(u).ravel()]
        )

    def unpack(self, w) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """θ (N+1, n), θ_{n+1} (N+1,) and u (N, n) of the variables w."""
        n, N = self.spec.n, self.spec.N
        w = np.asarray(w, float).ravel()
        a, b = n * (N + 1), n * (N + 1) + N + 1
        return w[:a].reshape(N + 1, n), w[a:b], w[b:].reshape(N, n)

    def bounds(self, theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(lbx, ubx)``: θ₀ fixed to ``theta0`` and θ_{n+1,0} = 0, everything else free."""
        n, N = self.spec.n, self.spec.N
        lo_th, hi_th = np.full((N + 1, n), -np.inf), np.full((N + 1, n), np.inf)
        lo_th[0] = hi_th[0] = theta0
        lo_e, hi_e = np.full(N + 1, -np.inf), np.full(N + 1, np.inf)
        lo_e[0] = hi_e[0] = 0.0
        free = np.full((N, n), np.inf)
        return self.pack(lo_th, lo_e, -free), self.pack(hi_th, hi_e, free)


_BUILT: dict[tuple, ExpertNLP] = {}


def _symbolic_nlp(spec: _Spec) -> tuple[dict, np.ndarray]:
    """The MX NLP ``{"x", "f", "g"}`` (the SX step and node equalities mapped over the grid) and ``lbg``."""
    n, N = spec.n, spec.N
    TH = ca.MX.sym("theta", n, N + 1)
    TE = ca.MX.sym("penalty_state", 1, N + 1)
    U = ca.MX.sym("u", n, N)
    w = ca.veccat(TH, TE, U)  # column-major: θ_0, θ_1, ..., then θ_{n+1}, then u_0, u_1, ...
    t_start, t_end = ca.DM(spec.t[:-1]).T, ca.DM(spec.t[1:]).T
    th1, te1, cost = spec.step.map(N)(TH[:, :-1], TE[:, :-1], U, t_start)
    D, _ = spec.terminal(TH[:, -1], TE[:, -1], TH[:, 0])
    g = [ca.vec(TH[:, 1:] - th1), ca.vec(TE[:, 1:] - te1)]
    if spec.formulation in ("chord", "chord+velocity"):  # e(θ_k, t_k) = 0, k = 1..N
        g.append(ca.vec(spec.error.map(N)(TH[:, 1:], t_end)))
    if spec.formulation != "chord":  # J(θ_k)u_k = ẋ_d(t_k) (or 0 for "null"), k = 0..N−1
        g.append(ca.vec(spec.velocity_error.map(N)(TH[:, :-1], U, t_start)))
    g = ca.vertcat(*g)
    f = ca.sum2(ca.sum1(cost)) + D
    return {"x": w, "f": f, "g": g}, np.zeros(g.numel())


def build_expert(
    problem: Problem,
    N: int | None = None,
    *,
    compiled: bool = False,
    cache_dir: str | os.PathLike | None = None,
    formulation: str = "tracking",
    ipopt_options: dict | None = None,
) -> ExpertNLP:
    """Build (or load) the peer's NLP; one per problem numbers, N and mode is kept in the process.

    Args:
        problem: The redres Problem (its public numbers only are read; θ(t₀) is not part of the NLP).
        N: Control intervals; default ``problem.N``.
        compiled: Generate the whole NLP as C and compile it (``gcc -O1``) into ``cache_dir``, or load
            it from there when it is cached.
        cache_dir: Where compiled libraries live; default a fresh temporary directory (compiled
            every time).
        formulation: One of :data:`FORMULATIONS` (see the module docstring).
        ipopt_options: IPOPT options over :data:`~redres.direct.DEFAULT_IPOPT`.

    Returns:
        The :class:`ExpertNLP`.
    """
    t_start = time.perf_counter()
    spec = _spec(problem, problem.N if N is None else N, formulation)
    opts = DEFAULT_IPOPT | dict(ipopt_options or {})
    memo = (
        spec.key,
        compiled,
        None if cache_dir is None else str(Path(cache_dir).resolve()),
        repr(sorted(opts.items())),
    )
    if memo in _BUILT:
        return _BUILT[memo]
    nlp_opts = {"print_time": False, "ipopt": opts}
    lbg = None
    compile_time = compile_once = 0.0
    library = None
    if compiled:
        folder = Path(cache_dir) if cache_dir is not None else Path(tempfile.mkdtemp(prefix="expert_peer_"))
        folder.mkdir(parents=True, exist_ok=True)
        name = f"expert_{spec.key}"
        library, meta_path = folder / f"{name}.so", folder / f"{name}.json"
        if not (library.exists() and meta_path.exists()):
            t_c = time.perf_counter()
            nlp, lbg = _symbolic_nlp(spec)
            solver = ca.nlpsol(name, "ipopt", nlp, nlp_opts)
            build_sym = time.perf_counter() - t_c
            generate_s, gcc_s, size = _compile(solver, folder, name, library)
            compile_time = time.perf_counter() - t_c - build_sym
            meta = {
                "key": spec.key,
                "compile_s": compile_time,
                "generate_s": generate_s,
                "gcc_s": gcc_s,
                "source_bytes": size,
                "flags": list(COMPILE_FLAGS),
                "ng": int(lbg.size),
            }
            tmp = meta_path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(meta))
            os.replace(tmp, meta_path)
        meta = json.loads(meta_path.read_text())
        compile_once = float(meta["compile_s"])
        lbg = np.zeros(int(meta["ng"]))
        solver = ca.nlpsol(name, "ipopt", str(library), nlp_opts)
    else:
        nlp, lbg = _symbolic_nlp(spec)
        solver = ca.nlpsol("expert", "ipopt", nlp, nlp_opts)
    built = ExpertNLP(
        spec=spec,
        solver=solver,
        lbg=lbg,
        ubg=lbg.copy(),
        compiled=compiled,
        library=library,
        build_time=time.perf_counter() - t_start - compile_time,
        compile_time=compile_time,
        compile_time_once=compile_once,
    )
    _BUILT[memo] = built
    return built


def _compile(solver: ca.Function, folder: Path, name: str, library: Path) -> tuple[float, float, int]:
    """Generate the NLP's functions as C (``generate_dependencies``) and compile them into ``library``.

    Returns:
        ``(generate_s, gcc_s, source_bytes)``.
    """
    t0 = time.perf_counter()
    cwd = os.getcwd()
    try:  # CasADi writes the generated file into the working directory
        os.chdir(folder)
        solver.generate_dependencies(f"{name}.c")
    finally:
        os.chdir(cwd)
    t1 = time.perf_counter()
    tmp = library.with_suffix(f".{os.getpid()}.tmp.so")
    cc = os.environ.get("CC", "gcc")
    subprocess.run([cc, *COMPILE_FLAGS, str(folder / f"{name}.c"), "-o", str(tmp), "-lm"], check=True)
    os.replace(tmp, library)  # atomically: a loaded library is never written into
    return t1 - t0, time.perf_counter() - t1, (folder / f"{name}.c").stat().st_size


# -- solving --------------------------------------------------------------------------------------------
def _project(spec: _Spec, theta: np.ndarray, t: float, tol: float = 1e-13, max_iter: int = 30) -> np.ndarray:
    """Minimum-norm Newton steps θ ← θ + J⁺ e(θ, t) onto the task at time t."""
    theta = np.array(theta, float)
    for _ in range(max_iter):
        e = np.array(spec.error(theta, t)).ravel()
        if np.linalg.norm(e) <= tol:
            break
        theta = theta + np.linalg.lstsq(np.array(spec.jacobian(theta)), e, rcond=None)[0]
    return theta


def _guess(spec: _Spec, theta0: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ (N+1, n), θ_{n+1} (N+1,) and u (N, n) to start IPOPT from (see the module docstring)."""
    N = spec.N
    h = (spec.t[-1] - spec.t[0]) / N
    theta = np.tile(theta0, (N + 1, 1))
    u = np.zeros((N, spec.n))
    if kind == "pinv":
        for k in range(N):
            J = np.array(spec.jacobian(theta[k]))
            u[k] = np.linalg.lstsq(J, np.array(spec.xdot(spec.t[k])).ravel(), rcond=None)[0]
            if spec.formulation == "null":
                u[k] = 0.0
            if not spec.formulation.startswith("chord"):  # the pseudoinverse motion, integrated by the step
                theta[k + 1] = np.array(spec.step(theta[k], 0.0, u[k], spec.t[k])[0]).ravel()
            else:  # the resolved-rate step projected back onto the task
                theta[k + 1] = _project(spec, theta[k] + h * u[k], spec.t[k + 1], tol=1e-12)
        if spec.formulation.startswith("chord"):
            u = np.diff(theta, axis=0) / h
    elif kind != "zeros":
        raise ValueError(f"guess must be 'pinv' or 'zeros', got {kind!r}")
    _, te, _ = _rollout(spec, theta0, u)
    return theta, te, u


def _rollout(spec: _Spec, theta0: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the controls u (N, n) from θ₀: θ (N+1, n), θ_{n+1} (N+1,), cost terms (N, 3)."""
    roll = spec.step.mapaccum("rollout", spec.N, 2)
    th, te, c = roll(theta0, 0.0, np.asarray(u).T, spec.t[None, :-1])
    return (
        np.vstack([theta0, np.array(th).T]),
        np.concatenate([[0.0], np.array(te).ravel()]),
        np.array(c).T,
    )


def expert_solve(
    problem: Problem,
    N: int | None = None,
    *,
    compiled: bool = False,
    cache_dir: str | os.PathLike | None = None,
    theta0=None,
    guess: str = "pinv",
    formulation: str = "tracking",
    ipopt_options: dict | None = None,
) -> dict[str, Any]:
    """Solve ``problem`` on N intervals with the peer's NLP.

    Args:
        problem: The redres Problem.
        N: Control intervals; default ``problem.N``.
        compiled: Run the compiled NLP (built once into ``cache_dir``, see :func:`build_expert`).
        cache_dir: The compiled libraries' folder.
        theta0: θ(t₀) [rad], shape (7,); default the problem's start pose. It is projected onto the
            task's start with the peer's own kinematics (it must be within 1e-6 of it).
        guess: ``"pinv"`` (the pseudoinverse motion) or ``"zeros"`` (θ_k = θ₀, u_k = 0).
        formulation: See :func:`build_expert`.
        ipopt_options: IPOPT options over redres's defaults.

    Returns:
        ``{"cost": Q*, "objective", "terms", "iterations", "status", "solve_time", "build_time",
        "compile_time", "compile_time_once", "N", "compiled", "theta" (N+1, 7), "u" (N, 7),
        "task_error", "shooting_error"}``. ``cost`` is the discrete Q* recomputed as redres does
        its own: the optimal controls integrated from θ₀ by the same RK4 step, plus D.
        ``task_error`` is the largest node task error of that motion [m or rad].
    """
    nlp = build_expert(
        problem,
        N,
        compiled=compiled,
        cache_dir=cache_dir,
        formulation=formulation,
        ipopt_options=ipopt_options,
    )
    spec = nlp.spec
    start = problem.start_pose() if theta0 is None else np.asarray(theta0, float)
    e0 = float(np.linalg.norm(np.array(spec.error(start, spec.t[0])).ravel()))
    if e0 > START_TOLERANCE:
        raise ValueError(f"theta0 is {e0:.3g} from the task's start (tolerance {START_TOLERANCE})")
    start = _project(spec, start, spec.t[0])
    th, te, u = _guess(spec, start, guess)
    lbx, ubx = nlp.bounds(start)
    t1 = time.perf_counter()
    res = nlp.solver(x0=nlp.pack(th, te, u), lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    solve_time = time.perf_counter() - t1
    stats = nlp.solver.stats()
    status = stats.get("return_status", "unknown")
    TH, _, U = nlp.unpack(res["x"])
    theta, penalty, c = _rollout(spec, start, U)
    _, Dterms = spec.terminal(theta[-1], penalty[-1], theta[0])
    s, Dterms = c.sum(axis=0), np.array(Dterms).ravel()
    terms = {
        "velocity": float(s[0]),
        "pose": float(s[1]),
        "velocity_limit": float(s[2]),
        "state_penalty": float(Dterms[1]),
        "periodic": float(Dterms[0]),
    }
    errs = np.array(spec.error.map(spec.N + 1)(theta.T, spec.t[None, :]))
    return {
        "cost": float(sum(terms.values())),
        "objective": float(res["f"]),
        "terms": terms,
        # IPOPT reports no iteration count when it refuses the NLP before iterating
        "iterations": 0 if status == "Not_Enough_Degrees_Of_Freedom" else int(stats.get("iter_count", 0)),
        "status": status,
        "solve_time": solve_time,
        "build_time": nlp.build_time,
        "compile_time": nlp.compile_time,
        "compile_time_once": nlp.compile_time_once,
        "N": spec.N,
        "compiled": nlp.compiled,
        "theta": theta,
        "u": U,
        "task_error": float(np.abs(errs).max()),
        "shooting_error": float(np.abs(theta - TH).max()),
    }


def expert_convergence(problem: Problem, Ns: Sequence[int] = (20, 40, 80, 160), **options) -> dict[str, Any]:
    """Q*(N) of the peer on grids refined by one ratio and its Richardson limit (last three grids).

    Args:
        problem: The problem.
        Ns: At least three increasing grid sizes, the last three refined by one ratio.
        **options: Passed to :func:`expert_solve`.

    Returns:
        ``{"N", "cost", "iterations", "status", "limit", "order"}``.
    """
    from .convergence import richardson  # the three-grid formula only: Q_∞ and p from Q(N)

    rows = [expert_solve(problem, N, **options) for N in Ns]
    cost = [r["cost"] for r in rows]
    limit, order = richardson(list(Ns)[-3:], cost[-3:])
    return {
        "N": list(Ns),
        "cost": cost,
        "iterations": [r["iterations"] for r in rows],
        "status": [r["status"] for r in rows],
        "limit": limit,
        "order": order,
    }


# -- fresh-process timing -----------------------------------------------------------------------------
def _problems() -> dict[str, Callable[[], Problem]]:
    from . import examples

    return {"panda": examples.panda_problem, "panda_pose": examples.panda_pose_problem}


def _since_process_start() -> float | None:
    """Seconds since this process started (Linux /proc; resolution one clock tick), or None."""
    try:
        start_ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return uptime - start_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def _one_run(args: argparse.Namespace, t_after_imports: float) -> dict[str, Any]:
    """One timed solve in this process: the peer, or :func:`redres.solve_direct` with ``--redres``."""
    problem = _problems()[args.problem]()
    if args.redres:
        from .direct import build_direct, solve_direct

        pb = problem.replace(N=args.N)
        sol = solve_direct(pb)
        t_cost = time.perf_counter() - t_after_imports
        out = {
            "solver": "redres",
            "cost": sol.cost,
            "iterations": sol.iterations,
            "status": sol.status,
            "solve_time": sol.solve_time,
            "build_time": sol.build_time,
            "mode": "compiled" if build_direct(pb).solver.name().endswith("kernels") else "interpreted",
        }
    else:
        res = expert_solve(
            problem, args.N, compiled=args.compiled, cache_dir=args.cache_dir, formulation=args.formulation
        )
        t_cost = time.perf_counter() - t_after_imports
        keys = (
            "cost",
            "iterations",
            "status",
            "solve_time",
            "build_time",
            "compile_time",
            "compile_time_once",
        )
        out = {"solver": "expert"} | {k: res[k] for k in keys}
        out["mode"] = "compiled" if args.compiled else "interpreted"
        out["formulation"] = args.formulation
    out |= {"problem": args.problem, "N": args.N, "after_imports_to_cost": t_cost}
    out["since_process_start"] = _since_process_start()
    return out


def benchmark(
    problem: str,
    runs: Sequence[tuple[str, int]],
    repeats: int = 3,
    cache_dir: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """Fresh-process timings of several solvers, alternated ``repeats`` times, with load averages.

    Args:
        problem: ``"panda"`` or ``"panda_pose"``.
        runs: ``(mode, N)`` pairs. Modes: ``"expert/<formulation>"`` (interpreted),
            ``"expert/<formulation>/compiled"`` (the library compiled first into ``cache_dir``, its
            compile time reported under ``setup``), ``"redres/cold"`` (an empty ``$REDRES_CACHE``
            per run: CasADi's derivatives), ``"redres/cached"`` (kernels compiled once into
            ``cache_dir/redres`` first) and ``"redres/cached/1"`` (the same on one thread).
        repeats: Rounds; each round runs every pair once, in order.
        cache_dir: Where the libraries and kernels go; default a fresh temporary directory.

    Returns:
        ``{"setup": {...}, "<mode>@<N>": {"runs": [...], "median": {...}}}``: each run's JSON line
        (see :func:`main`) plus ``wall`` (the whole process, measured from outside) and ``load``
        (the 1-, 5- and 15-minute load averages just before it started); medians of the numbers.
    """
    cache = Path(cache_dir) if cache_dir is not None else Path(tempfile.mkdtemp(prefix="expert_bench_"))
    cache.mkdir(parents=True, exist_ok=True)
    env0 = os.environ | {"PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    env0.pop("REDRES_CACHE", None)
    env0.pop("REDRES_THREADS", None)
    argvs: dict[str, tuple[list[str], dict]] = {}
    out: dict[str, Any] = {"problem": problem, "setup": {}}
    for mode, N in runs:
        parts, argv, env = mode.split("/"), [problem, "--N", str(N)], dict(env0)
        if parts[0] == "expert" and len(parts) in (2, 3) and parts[1] in FORMULATIONS:
            argv += ["--formulation", parts[1]]
            if parts[2:] == ["compiled"]:
                argv += ["--compiled", "--cache-dir", str(cache / "expert")]
                out["setup"][f"{mode}@{N}"] = _fresh(argv, env)  # compiles the library once
            elif parts[2:]:
                raise ValueError(f"unknown mode {mode!r}")
        elif parts[0] == "redres" and parts[1:] == ["cold"]:
            argv.append("--redres")
            env["REDRES_CACHE"] = ""  # replaced by a fresh directory per run
        elif parts[0] == "redres" and parts[1:] in (["cached"], ["cached", "1"]):
            argv.append("--redres")
            env["REDRES_CACHE"] = str(cache / "redres")
            if parts[2:]:
                env["REDRES_THREADS"] = "1"
            key = f"redres/compile@{N}"
            if key not in out["setup"]:
                code = (
                    "import time, redres as rr; from redres.expert_peer import _problems; "
                    f"pb = _problems()[{problem!r}]().replace(N={N}); t = time.perf_counter(); "
                    "rr.compile_kernels(pb); print(time.perf_counter() - t)"
                )
                done = subprocess.run(
                    [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
                )
                out["setup"][key] = {
                    "compile_s": float(done.stdout.split()[-1]),
                    "load": list(os.getloadavg()),
                }
        else:
            raise ValueError(f"unknown mode {mode!r}")
        argvs[f"{mode}@{N}"] = (argv, env)
    for _ in range(repeats):
        for name, (argv, env) in argvs.items():
            if env.get("REDRES_CACHE") == "":
                env = env | {"REDRES_CACHE": tempfile.mkdtemp(prefix="redres_cold_")}
            out.setdefault(name, {"runs": []})["runs"].append(_fresh(argv, env))
    for name in argvs:
        rows = out[name]["runs"]
        keys = [k for k, v in rows[0].items() if isinstance(v, float) and k != "cost"]
        out[name]["median"] = {
            k: float(np.median([r[k] for r in rows if r.get(k) is not None])) for k in keys
        }
    return out


def _fresh(argv: list[str], env: dict) -> dict[str, Any]:
    """``python -m redres.expert_peer argv`` in a fresh process: its JSON line, ``wall`` and ``load``."""
    load = os.getloadavg()
    t = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "redres.expert_peer", *argv], env=env, capture_output=True, text=True
    )
    wall = time.perf_counter() - t
    if done.returncode != 0:
        raise RuntimeError(f"run {argv} failed: {done.stderr.strip()[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1]) | {"wall": wall, "load": list(load)}


def main(argv: Sequence[str] | None = None, t_after_imports: float | None = None) -> None:
    """The CLI: one timed solve as a JSON line, or ``--bench`` for alternating fresh processes.

    The JSON line of a solve holds ``cost`` (Q*), ``iterations``, ``status``, ``solve_time``
    (IPOPT), ``build_time``, ``compile_time`` (this process; 0 on a cached library),
    ``compile_time_once``, ``after_imports_to_cost`` (seconds from after the imports to Q* in hand:
    the problem built, the NLP built or loaded, the solve and Q* recomputed) and
    ``since_process_start`` (the same, from the process's start, /proc resolution 10 ms).
    """
    t_after_imports = time.perf_counter() if t_after_imports is None else t_after_imports
    ap = argparse.ArgumentParser(prog="python -m redres.expert_peer", description=__doc__.splitlines()[0])
    ap.add_argument("problem", choices=("panda", "panda_pose"))
    ap.add_argument("--N", type=int, default=20)
    ap.add_argument("--compiled", action="store_true", help="the compiled NLP (built once into --cache-dir)")
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("--formulation", choices=FORMULATIONS, default="tracking")
    ap.add_argument("--redres", action="store_true", help="time redres's solve_direct instead")
    ap.add_argument(
        "--bench",
        default=None,
        metavar="MODE@N,...",
        help="alternating fresh-process runs, e.g. expert/tracking@15,expert/tracking/compiled@15,"
        "redres/cold@13,redres/cached@13 (see benchmark())",
    )
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    if args.bench:
        runs = [(item.split("@")[0], int(item.split("@")[1])) for item in args.bench.split(",")]
        print(json.dumps(benchmark(args.problem, runs, repeats=args.repeats, cache_dir=args.cache_dir)))
        return
    print(json.dumps(_one_run(args, t_after_imports)))


if __name__ == "__main__":
    main(t_after_imports=time.perf_counter())
