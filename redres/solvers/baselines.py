r"""Local redundancy resolution, for comparison with the global optimum.

Both baselines follow the task with θ̇ = J⁺ẋ + (I − J⁺J)u on the problem's grid (the model's
``step``) and repeat the cycle several times:

- ``"pseudoinverse"``: u = 0, the minimum-norm joint rate;
- ``"gradient_projection"``: u = −k ∇p(θ), the local descent of the pose cost p (eq. 37)
  (Liégeois' gradient projection), evaluated at each node in null-space coordinates,
  v_k = Z(θ_k)u_k, and held to first order between nodes like every redres control (the value
  at the interval's end from a predictor step).

Neither looks ahead, so neither is periodic in general: the joints drift from cycle to cycle,
and nothing keeps them inside the limits.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import _checks
from ..exceptions import InvalidOptionError
from ..model.problem import Problem
from ..results.verdict import judge

__all__ = ["LocalMotion", "local_motion"]

METHODS = ("pseudoinverse", "gradient_projection")


@dataclass(frozen=True)
class LocalMotion:
    """A locally resolved motion over several task cycles.

    Attributes:
        method: The baseline.
        t: Times [s], shape (cycles·N + 1,).
        theta: Joint angles [rad], shape (cycles·N + 1, n).
        u: The joint-space node controls, shape (cycles·N + 1, n).
        drift: |θ at the end of cycle c − θ at its start|_∞ [rad], shape (cycles,).
        cost: Q* of each cycle (the problem's cost functional, from that cycle's start), (cycles,).
        violations: The largest violation of each constraint group in each cycle.
    """

    method: str
    t: np.ndarray
    theta: np.ndarray
    u: np.ndarray
    drift: np.ndarray
    cost: np.ndarray
    violations: list[dict[str, float]]


def local_motion(
    problem: Problem,
    method: str = "pseudoinverse",
    cycles: int = 5,
    gain: float = 1.0,
    *,
    theta0=None,
) -> LocalMotion:
    """Integrate a local redundancy resolution over ``cycles`` repetitions of the task.

    Args:
        problem: The problem (task, grid and θ(t₀); the task must be periodic over [t₀, t_f]).
        method: ``"pseudoinverse"`` or ``"gradient_projection"``.
        cycles: Number of task cycles, >= 1.
        gain: k of the gradient projection, >= 0 [rad²/s per unit of p].
        theta0: The start pose [rad], shape (n,); default ``problem.theta0``.
    """
    _checks.choice("method", method, METHODS, InvalidOptionError)
    cycles = _checks.integer("cycles", cycles, 1, InvalidOptionError)
    if not np.isfinite(gain) or gain < 0:
        raise InvalidOptionError(f"gain must be finite and >= 0, got {gain}")
    model, N, n = problem.model, problem.N, problem.n
    th_sym = ca.SX.sym("theta", n)
    law = ca.Function(
        "local_law",
        [th_sym],
        [model.null_basis(th_sym) @ (-gain * ca.gradient(problem.pose_cost(th_sym), th_sym))],
    )
    if method == "pseudoinverse":
        v_of = lambda th: np.zeros(model.redundancy)
    else:
        v_of = lambda th: np.array(law(th)).ravel()
    pair = lambda v0, v1: [v0, v1] if model.hold.kind == "linear" else [v0, v0, v1, v1]  # the ends' hold
    step = lambda th, v0, v1, k: np.array(model.step(th, 0.0, *pair(v0, v1), problem.t[k])[0]).ravel()
    thetas = [np.asarray(problem.start_pose(theta0), float)]
    vs: list[np.ndarray] = []
    drift, cost, viol = [], [], []
    for _ in range(cycles):
        start = len(thetas) - 1
        th = thetas[-1]
        nodes = [v_of(th)]
        for k in range(N):
            v_end = v_of(step(th, nodes[-1], nodes[-1], k))  # the law at the predicted end of the interval
            th = step(th, nodes[-1], v_end, k)
            thetas.append(th)
            nodes.append(v_end)
        V = np.array(nodes)
        q, _, traj = model.cost(thetas[start], V)
        drift.append(float(np.abs(thetas[-1] - thetas[start]).max()))
        cost.append(q)
        viol.append(judge(problem, traj.theta, V).violations())
        vs += list(V[:-1])
    vs.append(V[-1])
    theta = np.array(thetas)
    t = problem.t0 + np.arange(cycles * N + 1) * problem.h
    Z = [np.array(model.null_basis(th)) for th in theta]
    return LocalMotion(
        method=method,
        t=t,
        theta=theta,
        u=np.array([z.T @ v for z, v in zip(Z, vs, strict=True)]),
        drift=np.array(drift),
        cost=np.array(cost),
        violations=viol,
    )
