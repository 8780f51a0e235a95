"""The arguments and messages of the inverse kinematics: start poses, the orientation or tool-axis
target checked, a point formatted for a message, and the :class:`~redres.PoseError` when no start
pose led to a feasible pose."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ... import _checks
from ...exceptions import InvalidProblemError, PoseError
from ..robots import Robot
from .steps import IKConstraints, box_midpoint

__all__ = ["as_rng", "axis_target", "failure_error", "format_point", "orientation_target", "start_poses"]


def start_poses(first, lo, hi, count: int, rng: np.random.Generator) -> list[np.ndarray]:
    """The given guess (clipped into the box), the box midpoint, then uniform samples in the box
    (in [−π, π] for a joint without limits)."""
    out = [] if first is None else [np.clip(first, lo, hi)]
    out.append(box_midpoint(lo, hi))
    a = np.where(np.isfinite(lo), lo, -np.pi)
    b = np.where(np.isfinite(hi), hi, np.pi)
    while len(out) < count:
        out.append(rng.uniform(a, b))
    return out[:count]


def as_rng(rng) -> np.random.Generator:
    """``rng`` if it is a numpy Generator, else a Generator seeded with it (an int or None)."""
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def axis_target(robot: Robot, R, axis, direction) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``(axis, direction)`` of an axis target, unit (3,) each, or ``(None, None)``."""
    if direction is None:
        return None, None
    if R is not None:
        raise InvalidProblemError("give orientation= or direction= (a tool axis), not both")
    if robot.rotation(ca.SX.sym("q", robot.n)) is None:
        raise InvalidProblemError(
            f"a tool axis needs a robot with an end-effector orientation (SerialChain); "
            f"{type(robot).__name__} has none"
        )
    out = []
    for name, v in (("axis", axis), ("direction", direction)):
        v = _checks.vector(name, v, 3)
        if not np.linalg.norm(v) > 0:
            raise InvalidProblemError(f"{name} must be a nonzero 3-vector")
        out.append(v / np.linalg.norm(v))
    return out[0], out[1]


def orientation_target(robot: Robot, orientation) -> np.ndarray | None:
    """The orientation R_d checked: a 3×3 rotation matrix (base frame), or None without one."""
    if orientation is None:
        return None
    if robot.rotation(ca.SX.sym("q", robot.n)) is None:
        raise InvalidProblemError(
            f"an orientation needs a robot with an end-effector orientation (SerialChain); "
            f"{type(robot).__name__} has none: pass position only"
        )
    try:
        R = np.array(orientation, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidProblemError(f"orientation must be a 3x3 rotation matrix, got {orientation!r}") from e
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InvalidProblemError(f"orientation must be a finite 3x3 rotation matrix, got shape {R.shape}")
    off = float(np.abs(R.T @ R - np.eye(3)).max())
    if off > 1e-9 or np.linalg.det(R) < 0:
        raise InvalidProblemError(
            f"orientation must be a rotation matrix (RᵀR = I to 1e-9, det R = +1), got "
            f"max|RᵀR − I| = {off:.3g}, det R = {np.linalg.det(R):.6g}; orthonormalize it first"
        )
    return R


def _reach_note(robot: Robot, position: np.ndarray) -> str:
    """The point's distance from the base and the arm's reach, for a robot that has ``workspace_radii``."""
    radii = getattr(robot, "workspace_radii", None)
    if radii is None:
        return ""
    base = getattr(robot, "base", np.zeros(position.size))
    dist = float(np.linalg.norm(position - base))
    return f"; the point is {dist:.6g} from the base, the arm reaches [{radii[0]:.6g}, {radii[1]:.6g}]"


def format_point(x: np.ndarray) -> str:
    """A point for a message, rounding-level entries (e.g. sin π) shown as 0."""
    a = np.asarray(x, float).ravel()
    a = np.where(np.abs(a) > 1e-12 * max(1.0, float(np.abs(a).max(initial=0.0))), a, 0.0)
    return "[" + ", ".join(f"{v:.6g}" for v in a) + "]"


def _blocking_advice(constraints: IKConstraints, poses) -> str:
    """What to try when every pose found within the limits hits an obstacle: a row violated at
    every one of them is named (a self-collision pair there is most often a capsule fit too coarse
    for two links that the meshes keep apart), else more starts or another guess."""
    values = np.array([constraints.obstacle_values(c.theta) for c in poses])  # (poses, rows)
    everywhere = np.flatnonzero(np.all(values > 0, axis=0))
    if everywhere.size == 0:
        return "try more starts= or another guess="
    i = int(everywhere[np.argmax(values[:, everywhere].min(axis=0))])
    where = (
        f"{constraints.names[i]} is violated at every one of the {len(poses)} poses found (r from "
        f"{values[:, i].min():.3g} to {values[:, i].max():.3g})"
    )
    if constraints.self_rows[i]:
        return (
            f"{where}: the capsules fitted to those two links may be too coarse to keep them apart "
            "where their meshes are clear; leave that pair out with the robot's SRDF "
            "(SerialChain.from_urdf(..., srdf=...) disables the pairs it lists), with "
            "Problem(self_collision=[the pairs to keep, by capsule name]), or self_collision=False"
        )
    return f"{where}: it blocks the task's start; move it or the path, or give another guess="


def failure_error(
    robot, what: str, x, candidates, constraints: IKConstraints, lo, hi, tol, count
) -> PoseError:
    """The PoseError when no candidate is feasible; its distance is the smallest residual reached
    within the joint limits."""
    best = min(c.residual_within_limits for c in candidates)
    in_box = [c for c in candidates if c.reached and c.within_limits]
    outside = [c for c in candidates if c.reached and not c.within_limits]
    if in_box:
        c = min(in_box, key=lambda c: c.obstacle_value)
        r = constraints.obstacle_values(c.theta)
        message = (
            f"inverse_kinematics: every pose found for {what} within the joint limits hits an "
            f"obstacle ({count} starts); the least violation is {constraints.names[int(np.argmax(r))]} "
            f"with r = {r.max():.3g} > 0; {_blocking_advice(constraints, in_box)}"
        )
        return PoseError(message, c.residual, tol)
    if outside:
        c = min(outside, key=lambda c: c.limit_violation)
        joints = ", ".join(
            f"{robot.joint_names[i]} at {c.theta[i]:.4g} rad (limits [{lo[i]:.4g}, {hi[i]:.4g}])"
            for i in np.flatnonzero((c.theta < lo) | (c.theta > hi))
        )
        message = (
            f"inverse_kinematics: no pose within the joint limits reaches {what} ({count} starts; "
            f"the smallest residual within them is {best:.3g}, tolerance {tol:g}): the point is "
            f"reachable only outside the limits; the pose nearest to them (residual "
            f"{c.residual:.3g}) has {joints}; pass joint_limits=False to accept such a pose"
        )
        return PoseError(message, best, tol)
    message = (
        f"inverse_kinematics: no pose reaches {what}: the smallest residual is {best:.3g} "
        f"(tolerance {tol:g}, {count} starts){_reach_note(robot, x)}"
    )
    return PoseError(message, best, tol)
