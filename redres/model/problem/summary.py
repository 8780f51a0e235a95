"""A problem as numbers: the JSON-able summary that saved files and reports carry
(:func:`describe`, :meth:`Problem.describe <redres.Problem.describe>`) and the differences of two
(:func:`describe_differences`)."""

from __future__ import annotations

import json
from typing import Any

from ..._casadi import function_hash

__all__ = ["describe", "describe_differences"]


def describe(problem: Any) -> dict:
    """A JSON-able summary of a :class:`~redres.Problem`'s numbers (for reports and saved files):
    what a saved Solution is matched against and two problems are compared by. (``problem`` is
    typed ``Any``: this module is imported by the Problem's own.)"""
    lim = lambda b: None if b is None else [b[0].tolist(), b[1].tolist()]
    return {
        "robot": repr(problem.robot),
        "task": repr(problem.task),
        "n": problem.n,
        "m": problem.m,
        "t0": problem.t0,
        "tf": problem.tf,
        "N": problem.N,
        "theta0": None if problem.theta0 is None else problem.theta0.tolist(),
        "velocity_weight": problem.velocity_weight.tolist(),
        "pose_weight": problem.pose_weight,
        "joint_limits": lim(problem.joint_limits),
        "velocity_limits": lim(problem.velocity_limits),
        "obstacles": [o.description() for o in problem.obstacles],
        "state_penalty_weights": problem.state_penalty_weights.tolist(),
        "velocity_penalty_weights": problem.velocity_penalty_weights.tolist(),
        "periodic_weights": problem.periodic_weights.tolist(),
        "state_terminal_weight": problem.state_terminal_weight,
        # redres < 0.4 called the paper's boundary "periodic" and knew only its obstacle form:
        # the keys below keep those problems' descriptions (and their files and caches) as they were
        "boundary": {"periodic-positions": "periodic", "periodic": "periodic+rates"}.get(
            problem.boundary, problem.boundary
        ),
        **({"rate_periodic_weights": problem.rate_periodic_weights.tolist()} if problem.closes_rates else {}),
        **(
            {"obstacle_penalty": "depth", "obstacle_scale": problem.obstacle_scale}
            if problem.obstacles and problem.obstacle_penalty == "depth"
            else {}
        ),
        "substeps": problem.substeps,
        **({"hold": problem.hold} if problem.hold != "linear" else {}),
        **(
            {
                "acceleration_limits": lim(problem.acceleration_limits),
                "acceleration_penalty_weights": problem.acceleration_penalty_weights.tolist(),
            }
            if problem.acceleration_limits is not None
            else {}
        ),
        "damping": problem.damping,
        "singularity_threshold": problem.singularity_threshold,
        **({} if problem.null_directions is None else {"null_directions": list(problem.null_directions)}),
        # the symbolic parts, by content (two problems with equal hashes are the same problem)
        "robot_hash": problem.robot.fingerprint(),
        "task_hash": problem.task.fingerprint(),
        "pose_cost_hash": function_hash(problem.pose_cost),
        "obstacles_hash": function_hash(
            *(ob.fingerprint(problem.robot, problem.capsules) for ob in problem.obstacles)
        ),
        **({"capsules": [repr(c) for c in problem.capsules]} if problem.capsules else {}),
    }


def describe_differences(first: dict, second: dict) -> list[str]:
    """``"<key> <first value> vs <second value>"`` for each key in which two :meth:`Problem.describe`
    dicts differ (θ(t₀) aside; compared as JSON), each value shortened to 40 characters."""
    first, second = (json.loads(json.dumps(d)) for d in (first, second))
    missing = object()
    short = lambda v: "(none)" if v is missing else (r if len(r := repr(v)) <= 40 else r[:37] + "...")
    return [
        f"{k} {short(first.get(k, missing))} vs {short(second.get(k, missing))}"
        for k in sorted((set(first) | set(second)) - {"theta0"})
        if first.get(k, missing) != second.get(k, missing)
    ]
