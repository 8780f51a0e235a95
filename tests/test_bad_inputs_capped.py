"""Bad inputs of issue 30 (items 5-9, 11): resources capped before the work, clear errors.

Every test feeds the input that ran long, ran out of memory or raised a raw error before, and
checks the estimate, the refusal or the clear redres error it gives now.
"""

import time

import numpy as np
import pytest

import redres as rr
from redres.model.world import self_collision as sc_module
from redres.model.world.geometry import capsule_capsule_distance


def _panda_capsules(copies: int) -> list[rr.Capsule]:
    """``copies`` capsules on each of the Panda's 8 links (joint to joint), of growing radii."""
    pts = [*(f"joint{i}" for i in range(1, 8)), "ee"]
    return [
        rr.Capsule(f"link{i}_{k}", (pts[i], pts[i + 1]), 0.03 + 0.01 * k)
        for k in range(copies)
        for i in range(len(pts) - 1)
    ]


def test_the_automatic_self_collision_pairs_are_those_of_an_independent_check():
    """The screening in numbers (bounding balls, then one mapped distance) keeps exactly the pairs
    that the public distance, pair by pair and pose by pose, keeps."""
    robot, caps = rr.examples.panda(), _panda_capsules(1)
    kept = sc_module.self_collision_pairs(robot, tuple(caps))
    lo, hi = robot.joint_limits
    poses = np.random.default_rng(0).uniform(lo, hi, (sc_module.SELF_SAMPLES, robot.n))
    at = [robot.points(th) for th in poses]
    expected, candidates = [], sc_module.candidate_pairs(robot, caps)
    for i, j in candidates:
        a, b = caps[i], caps[j]
        touching = np.mean(
            [
                capsule_capsule_distance(
                    *(p[k] for k in a.points), a.radius, *(p[k] for k in b.points), b.radius
                )
                <= 0
                for p in at
            ]
        )
        if touching < sc_module.ALWAYS_TOUCHING:
            expected.append((a.name, b.name))
    assert [(a.name, b.name) for a, b in kept] == expected and 0 < len(expected) < len(candidates)


def test_the_automatic_self_collision_is_estimated_before_it_is_built():
    """Before: 6, 15 and 30 capsules took 3.8 s, 26 s and 141 s to build a Problem, 300 did not
    finish in 240 s, without a word. Now: 30 capsules build in about a second with the estimate;
    90 are refused at once, with the estimate and how to cut it."""
    base = rr.examples.panda_problem()
    t = time.perf_counter()
    with pytest.warns(UserWarning, match=r"self_collision: 35 capsules make \d{3} candidate pairs") as w:
        pb = base.replace(N=12, capsules=_panda_capsules(5), obstacle_penalty="depth")
    assert time.perf_counter() - t < 15
    message = str(w[0].message)
    assert "N + 1 = 13 nodes" in message and "self_collision=[('a', 'b'), ...]" in message
    assert "give fewer capsules" in message and "self_collision=False" in message
    assert 0 < len(pb.obstacle_pairs[-1]) <= len(sc_module.candidate_pairs(base.robot, pb.capsules))
    t = time.perf_counter()
    refused = (
        r"self_collision: 84 capsules make [\d,]+ candidate pairs.*than MAX_SELF_PAIRS = 2,000; give fewer"
    )
    with pytest.raises(rr.InvalidProblemError, match=refused):
        base.replace(N=12, capsules=_panda_capsules(12), obstacle_penalty="depth")
    assert time.perf_counter() - t < 2
    few = base.replace(N=12, capsules=_panda_capsules(12), self_collision=False)
    assert not any(
        isinstance(ob, rr.SelfCollision) for ob in few.obstacles
    )  # an explicit choice: no estimate


def test_a_hard_solve_of_an_infeasible_task_stops_at_its_budget_and_says_what_was_not_met(monkeypatch):
    """Before: solve_direct(constraints="hard") on an infeasible task ran past 120 s without a word."""
    from redres.solvers.direct import solve as solve_module

    pb = rr.examples.paper_problem(N=30)
    assert solve_module.hard_time_budget(pb) == max(60.0, 50 * pb.resource_estimate()["solve_time"])
    with pytest.warns(rr.JointLimitWarning):  # the task needs more
        tight = pb.replace(joint_limits=(np.full(3, -0.3), np.full(3, 0.3)))
    monkeypatch.setattr(solve_module, "HARD_MIN_SECONDS", 2.0)
    t = time.perf_counter()
    with pytest.warns(UserWarning) as caught:
        sol = rr.solve_direct(tight, constraints="hard", compiled=False)
    assert time.perf_counter() - t < 30  # the build, then 2 s of IPOPT
    budget = [str(w.message) for w in caught if "time budget" in str(w.message)]
    assert sol.solver_status == "Maximum_WallTime_Exceeded" and not sol.converged and len(budget) == 1
    assert "stopped at its time budget after" in budget[0] and "ipopt_options={'max_wall_time'" in budget[0]
    assert "not met: joint_limits" in budget[0] and "not met: joint_limits" in sol.message
    assert sol.solve_time < 4
    given = rr.solve_direct(tight, constraints="hard", compiled=False, ipopt_options={"max_iter": 2})
    assert given.solver_status == "Maximum_Iterations_Exceeded"  # the user's options, no budget word
