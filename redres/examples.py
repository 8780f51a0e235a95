"""Ready-made problems: the paper's example (Section 5) and friends."""

from __future__ import annotations

import numpy as np

from .obstacles import SphereObstacle
from .problem import Problem
from .robots import PlanarArm
from .tasks import Circle

__all__ = ["PAPER_THETA0", "paper_problem", "planar_problem"]

#: The paper's initial pose θ(0) [rad] (Section 5, rounded to 3 decimals there).
PAPER_THETA0 = (-1.521, 1.951, 1.353)


def paper_problem(constraints: bool = True, **changes) -> Problem:
    r"""The seed paper's 3-dof example (Section 5, Table 2, eqs. 36–38).

    - ``PlanarArm([3.0, 2.5, 2.0])``, task x(t) = (3 − cos 2πt, −sin 2πt), t ∈ [0, 1], N = 100;
    - θ(0) = [−1.521, 1.951, 1.353] (projected onto Γ(x(0))), W = I, k_h = 1,
      p = 1/√det(JJᵀ);
    - joint limits ±[1.7, 2.1, 2.1] rad, joint-rate limits ±2 rad/s (Table 2);
    - the obstacle r₇ of eq. 38: a disc of radius √2 at (4.3, −3.0) against the end of link 2.

    The penalty weights are **not** in the paper; they are this project's choice:
    φᵢ = 100 (all seven state constraints), K_t = 100·I₆, K_f = 1000·I₃, k_f = 1000.
    With ``constraints=False`` the velocity-limit and state penalties are off (φ = 0, K_t = 0);
    the limits are kept so that violations can still be reported.

    Args:
        constraints: Whether the inequality constraints are penalized (Fig. 2) or not (Fig. 1).
        **changes: Fields of :class:`~redres.Problem` to override (e.g. ``N=200``).
    """
    arm = PlanarArm([3.0, 2.5, 2.0])
    task = Circle(center=(3.0, 0.0), radius=1.0, period=1.0, start_angle=np.pi)
    weight = 100.0 if constraints else 0.0
    fields = dict(
        robot=arm,
        task=task,
        theta0=PAPER_THETA0,
        t0=0.0,
        tf=1.0,
        N=100,
        velocity_weight=np.eye(3),
        pose_weight=1.0,
        joint_limits=(-np.array([1.7, 2.1, 2.1]), np.array([1.7, 2.1, 2.1])),
        velocity_limits=(-2.0 * np.ones(3), 2.0 * np.ones(3)),
        obstacles=(SphereObstacle(center=(4.3, -3.0), radius=np.sqrt(2.0), point="link2_end", name="r7"),),
        state_penalty_weights=weight,
        velocity_penalty_weights=weight,
        periodic_weights=1000.0,
        state_terminal_weight=1000.0,
        boundary="periodic",
    )
    fields.update(changes)
    return Problem(**fields)


def planar_problem(n: int, constraints: bool = False, **changes) -> Problem:
    """An n-link planar arm (total reach 7.5, like the paper's) tracking a circle of radius 1.

    The start pose is a curl θᵢ = 3.5/n (the arm bent into an arc, its end effector about 4.2
    from the base); the circle starts there, lies between it and the base, and is traced once
    per second counter-clockwise. With
    ``constraints`` the joints are limited to ±2.5 rad and ±3 rad/s with the paper's weights.
    Used for the scaling benchmarks and tests with many degrees of redundancy.

    Args:
        n: Number of links, >= 3.
        constraints: Whether joint and rate limits are penalized.
        **changes: Fields of :class:`~redres.Problem` to override.
    """
    arm = PlanarArm(np.full(n, 7.5 / n))
    theta0 = np.full(n, 3.5 / n)
    x0 = arm.forward_kinematics(theta0)
    inward = -x0 / np.linalg.norm(x0)
    task = Circle(
        center=x0 + inward, radius=1.0, period=1.0, start_angle=float(np.arctan2(-inward[1], -inward[0]))
    )
    weight = 100.0 if constraints else 0.0
    fields = dict(
        robot=arm,
        task=task,
        theta0=theta0,
        N=100,
        joint_limits=(-2.5 * np.ones(n), 2.5 * np.ones(n)),
        velocity_limits=(-3.0 * np.ones(n), 3.0 * np.ones(n)),
        state_penalty_weights=weight,
        velocity_penalty_weights=weight,
    )
    fields.update(changes)
    return Problem(**fields)
