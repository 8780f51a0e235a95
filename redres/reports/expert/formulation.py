"""The expert peer's formulation: its own Panda kinematics, the task rebuilt, the interval step.

See :mod:`redres.reports.expert` for the formulations and why the continuous problem is redres's.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ...model.problem import Problem
from ...model.tasks import Circle, PoseTask
from ...model.world import BallObstacle

__all__ = [
    "FORMULATIONS",
    "PANDA_A",
    "PANDA_ALPHA",
    "PANDA_D",
    "PANDA_FLANGE",
    "PEER_VERSION",
    "PandaKinematics",
    "Spec",
    "geometric_jacobian",
    "panda_chain",
    "point_of",
    "spec_of",
    "vee",
]

#: Bumped whenever the NLP written here changes (part of the compiled library's key).
PEER_VERSION = 1

# The Franka Emika Panda, modified (Craig) DH: T_i = Rx(α_i) Tx(a_i) Rz(θ_i) Tz(d_i) [m, rad].
PANDA_A = (0.0, 0.0, 0.0, 0.0825, -0.0825, 0.0, 0.088)
PANDA_D = (0.333, 0.0, 0.316, 0.0, 0.384, 0.0, 0.0)
PANDA_ALPHA = (0.0, -np.pi / 2, np.pi / 2, np.pi / 2, -np.pi / 2, np.pi / 2, np.pi / 2)
#: The flange, along the last z axis [m].
PANDA_FLANGE = 0.107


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
    if not isinstance(task, PoseTask):
        return xd, None
    Rd = ca.Function("R_d", [t], [ca.SX(task.rotation(t))], ["t"], ["R_d"])
    return xd, Rd


# -- the formulation -----------------------------------------------------------------------------------------
#: The peer's formulations (see the module docstring): ``"tracking"`` (the default: θ̇ = u_k + J⁺(ẋ_d −
#: J u_k), node equalities J(θ_k)u_k = ẋ_d(t_k)), ``"chord"`` (θ̇ = u_k, node task equalities),
#: ``"null"`` (the same rate, J(θ_k)u_k = 0: u_k the null-space part) and, for the record,
#: ``"chord+velocity"`` (both node equalities with θ̇ = u_k: over-determined).
FORMULATIONS = ("tracking", "chord", "null", "chord+velocity")


@dataclass(frozen=True, eq=False)
class Spec:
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


def _checked(pb: Problem, formulation: str) -> np.ndarray:
    """Refuse what the peer does not write; the 5 poses its kinematics were checked at (5, 7)."""
    if formulation not in FORMULATIONS:
        raise ValueError(f"formulation must be one of {FORMULATIONS}, got {formulation!r}")
    if pb.n != 7 or pb.robot.dim != 3:
        raise NotImplementedError("expert peer: written for the Franka Panda (n = 7, spatial)")
    if pb.damping != 0:
        raise NotImplementedError("expert peer: the damped pseudoinverse (damping > 0) changes the problem")
    kin = PandaKinematics()
    probe = np.random.default_rng(0).uniform(-2, 2, (5, 7))
    fk_gap = max(np.abs(np.array(kin.fk(q)).ravel() - pb.robot.forward_kinematics(q)).max() for q in probe)
    if fk_gap > 1e-12:
        raise NotImplementedError(
            f"expert peer: the problem's robot is not the Panda (FK differs by {fk_gap:.3g})"
        )
    return probe


def _pose_cost(pb: Problem, th: ca.SX, Jp: ca.SX, probe: np.ndarray) -> ca.SX:
    """p(θ) = 1/√max(det(J_p J_pᵀ), 1e-12), checked against the problem's pose cost at ``probe``."""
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
    return pose


def _state_penalty(pb: Problem, th: ca.SX, origins, p: ca.SX, key: dict) -> ca.SX:
    """g_{n+1}(θ) = Σ φ_i max(0, r_i)², r(θ) <= 0: upper and lower joint limits, then the spheres."""
    n = pb.n
    r: list[ca.SX] = []
    if pb.joint_limits is not None:
        lo, hi = pb.joint_limits
        r += [th[i] - hi[i] if np.isfinite(hi[i]) else ca.SX(-1.0) for i in range(n)]
        r += [lo[i] - th[i] if np.isfinite(lo[i]) else ca.SX(-1.0) for i in range(n)]
        key["joint_limits"] = [lo.tolist(), hi.tolist()]
    if pb.closes_rates or (pb.obstacles and pb.obstacle_penalty != "paper"):
        raise NotImplementedError(
            "expert peer: the paper's formulation only (boundary='periodic-positions' or 'natural', "
            "obstacle_penalty='paper'), as the examples have it"
        )
    key["obstacles"] = []
    for ob in pb.obstacles:
        if not isinstance(ob, BallObstacle) or ob.point is None:
            raise NotImplementedError(f"expert peer: only balls against a robot point, got {ob!r}")
        d = point_of(ob.point, origins, p) - ca.DM(ob.center)
        r.append(ob.radius**2 - ca.dot(d, d))
        key["obstacles"].append([np.asarray(ob.center).tolist(), ob.radius, ob.point])
    phi = np.asarray(pb.state_penalty_weights, float)
    key["phi"] = phi.tolist()
    return ca.sum1(ca.DM(phi) * ca.fmax(ca.vertcat(*r), 0) ** 2) if r else ca.SX(0)


def _rate_penalty(pb: Problem, g: ca.SX, key: dict) -> ca.SX:
    """½ Σ K_t,i max(0, (A g − b)_i)² of the joint rates g (upper limits, then lower)."""
    if pb.velocity_limits is None:
        return ca.SX(0)
    n = pb.n
    vlo, vhi = pb.velocity_limits
    excess = ca.vertcat(
        *[g[i] - vhi[i] if np.isfinite(vhi[i]) else ca.SX(-1.0) for i in range(n)],
        *[vlo[i] - g[i] if np.isfinite(vlo[i]) else ca.SX(-1.0) for i in range(n)],
    )
    key["velocity_limits"] = [vlo.tolist(), vhi.tolist()]
    return 0.5 * ca.sum1(ca.DM(np.asarray(pb.velocity_penalty_weights, float)) * ca.fmax(excess, 0) ** 2)


def _rk4_step(rhs: ca.Function, th, te, u, t, h: float) -> ca.Function:
    """One RK4 step of (θ, θ_{n+1}, the running cost's terms) under the constant control u."""
    n = th.numel()

    def f(z: ca.SX, tau: ca.SX) -> ca.SX:
        return ca.vertcat(*rhs.call([z[:n], u, tau]))

    z0 = ca.vertcat(th, te, ca.SX.zeros(3))
    k1 = f(z0, t)
    k2 = f(z0 + h / 2 * k1, t + h / 2)
    k3 = f(z0 + h / 2 * k2, t + h / 2)
    k4 = f(z0 + h * k3, t + h)
    z1 = z0 + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function(
        "expert_step",
        [th, te, u, t],
        [z1[:n], z1[n], z1[n + 1 :]],
        ["theta", "penalty_state", "u", "t"],
        ["theta_next", "penalty_state_next", "cost"],
        {"cse": True},
    )


def _terminal(pb: Problem) -> ca.Function:
    """D = ½ΔθᵀK_fΔθ + ½k_f θ_{n+1}(t_f)² (periodic) or ½k_f θ_{n+1}(t_f)², and its two terms."""
    n = pb.n
    thf, tef, th0 = ca.SX.sym("theta_f", n), ca.SX.sym("penalty_state_f"), ca.SX.sym("theta_0", n)
    dth = thf - th0
    Dp = (
        0.5 * ca.dot(dth, ca.DM(np.asarray(pb.periodic_weights, float)) * dth)
        if pb.closes_positions
        else ca.SX(0)
    )
    De = 0.5 * pb.state_terminal_weight * tef**2
    return ca.Function(
        "terminal",
        [thf, tef, th0],
        [Dp + De, ca.vertcat(Dp, De)],
        ["theta_f", "penalty_state_f", "theta_0"],
        ["D", "terms"],
    )


def spec_of(problem: Problem, N: int, formulation: str = "tracking") -> Spec:
    """The peer's interval step, node equalities, terminal cost and the key of every number they hold."""
    pb = problem
    probe = _checked(pb, formulation)
    n, N = 7, int(N)
    h = (pb.tf - pb.t0) / N
    xd, Rd = _task_functions(pb)
    m = 6 if Rd is not None else 3
    th, te, u, t = ca.SX.sym("theta", n), ca.SX.sym("penalty_state"), ca.SX.sym("u", n), ca.SX.sym("t")
    origins, axes, p, R = panda_chain(th)
    J6 = geometric_jacobian(origins, axes, p)
    pose = _pose_cost(pb, th, J6[:3, :], probe)

    # the task: e = x_d − f (and ½ vee(R_d Rᵀ − R R_dᵀ)), its Jacobian and its rate ẋ_d
    e, J = xd(t) - p, J6[:3, :]
    xdot = ca.jacobian(xd(t), t)
    if Rd is not None:  # ω_d with [ω_d]× = Ṙ_d R_dᵀ (base frame)
        S, Rt = Rd(t) @ R.T, Rd(t)
        e, J = ca.vertcat(e, 0.5 * vee(S - S.T)), J6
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
    key: dict[str, Any] = {
        "version": PEER_VERSION,
        "casadi": ca.__version__,  # type: ignore[attr-defined]  # absent from casadi's stubs
        "formulation": formulation,
        "N": N,
        "t0": pb.t0,
        "tf": pb.tf,
    }
    ge = _state_penalty(pb, th, origins, p, key)
    W = np.asarray(pb.velocity_weight, float)
    running = ca.vertcat(0.5 * ca.dot(g, ca.DM(W) @ g), pb.pose_weight * pose, _rate_penalty(pb, g, key))
    key |= {
        "W": W.tolist(),
        "k_h": pb.pose_weight,
        "K_t": np.asarray(pb.velocity_penalty_weights, float).tolist(),
        "K_f": np.asarray(pb.periodic_weights, float).tolist(),
        "k_f": pb.state_terminal_weight,
        "boundary": pb.boundary,
    }
    # θ̇ = g, θ̇_{n+1} = g_{n+1}(θ), ċ = (½gᵀWg, k_h p(θ), velocity-limit penalty); RK4, one step
    step = _rk4_step(ca.Function("rhs", [th, u, t], [g, ge, running]), th, te, u, t, h)
    # the task enters the NLP through x_d, ẋ_d (and R_d) at the nodes and RK4 stages: sample
    # them on the grid of half steps
    ts = np.linspace(pb.t0, pb.tf, 2 * N + 1)
    key["x_d"] = np.array(xd.map(ts.size)(ts[None, :])).ravel().tolist()
    key["xdot_d"] = np.array(xdot_fn.map(ts.size)(ts[None, :])).ravel().tolist()
    if Rd is not None:
        key["R_d"] = np.array(Rd.map(ts.size)(ts[None, :])).ravel().tolist()
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:20]
    tk = np.linspace(pb.t0, pb.tf, N + 1)
    return Spec(n, m, N, tk, formulation, step, error, jac, velocity_error, _terminal(pb), xdot_fn, digest)
