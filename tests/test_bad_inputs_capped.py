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
    with pytest.raises(rr.InvalidProblemError, match=refused):  # a SelfCollision() without pairs: the same
        base.replace(
            N=12, capsules=_panda_capsules(12), obstacle_penalty="depth", obstacles=(rr.SelfCollision(),)
        )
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


def test_a_1e300_collision_box_is_refused_by_name_and_the_enclosing_capsule_scales(tmp_path):
    """Before: OverflowError from np.roots."""
    from redres.model.world.geometry import enclosing_capsule

    urdf = tmp_path / "box.urdf"
    urdf.write_text(
        """<robot name="b"><link name="base"/>
  <link name="l1"><collision><geometry><box size="1e300 0.1 0.1"/></geometry></collision></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
  <joint name="j2" type="fixed"><parent link="l1"/><child link="tip"/><origin xyz="0.3 0 0"/></joint>
</robot>"""
    )
    refused = r"link l1: its <box> of dimensions \[1e\+300, 0\.1, 0\.1\] is larger than MAX_COLLISION_EXTENT"
    with pytest.raises(rr.InvalidProblemError, match=refused + r" = 1000 m; give its size in meters"):
        rr.SerialChain.from_urdf(urdf, end_effector="tip", collision=True)
    for scale in (1e-250, 1.0, 1e250):  # the same shape at any size: the fit scales with it
        a, b, r = enclosing_capsule("box", (0.4 * scale, 0.1 * scale, 0.1 * scale))
        a1, b1, r1 = enclosing_capsule("box", (0.4, 0.1, 0.1))
        assert r == pytest.approx(r1 * scale, rel=1e-12)
        np.testing.assert_allclose((b - a) / scale, b1 - a1, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("scale", [1e300, 1e-200])
def test_normals_and_axes_whose_length_over_or_underflows_are_directions(scale):
    """Before: (1e300, 1e300) and (1e-200, 1e-200) were reported as "must be nonzero"."""
    from redres.model.world import CylinderObstacle, HalfSpaceObstacle

    hs = HalfSpaceObstacle(normal=(scale, scale), offset=scale)
    np.testing.assert_allclose(hs.normal, [2**-0.5, 2**-0.5], rtol=1e-15)
    assert hs.offset == pytest.approx(2**-0.5, rel=1e-15)  # the plane n·x = offset, n unit
    cyl = CylinderObstacle((0.5, 0, 0.4), (0, 0, scale), 0.05, 0.8)
    np.testing.assert_array_equal(cyl.axis, [0, 0, 1])
    task = rr.AxisTask(rr.Circle(center=(0.5, 0, 0.4), radius=0.05, period=1.0), axis=(0, scale, scale))
    np.testing.assert_allclose(task.axis, [0, 2**-0.5, 2**-0.5], rtol=1e-15)
    with pytest.raises(
        rr.InvalidProblemError, match=r"half-space normal must be nonzero \(it is a direction\)"
    ):
        HalfSpaceObstacle(normal=(0.0, 0.0), offset=1.0)
    with pytest.raises(
        rr.InvalidProblemError, match=r"normal .* is nonzero but its squared length (over|under)flows"
    ):
        rr.model.world.geometry.point_halfspace_distance((0.0, 0.0), (scale, scale), 1.0)


def test_a_3d_obstacle_on_a_planar_arm_is_refused_by_the_problem():
    """Before: Problem accepted a 3-D half-space on a planar arm; the solve refused it, with an
    internal function's name."""
    from redres.model.world import HalfSpaceObstacle

    pb = rr.examples.paper_problem(N=10)
    refused = r"half-space: its normal has 3 coordinates, the robot's points have 2: give it 2-D vectors"
    with pytest.raises(rr.InvalidProblemError, match=refused + r" .*a planar arm's world is its plane"):
        pb.replace(obstacles=(HalfSpaceObstacle(normal=(0, 0, 1), offset=-1.0),), obstacle_penalty="depth")
    ok = pb.replace(obstacles=(HalfSpaceObstacle(normal=(0, 1), offset=-1.0),), obstacle_penalty="depth")
    assert [type(ob).__name__ for ob in ok.obstacles] == ["HalfSpaceObstacle"]


def test_a_checkpoint_that_cannot_be_created_says_so_not_that_it_cannot_be_read(tmp_path, monkeypatch):
    """Before: a checkpoint in an immutable folder said "no permission to read" a missing file."""
    import errno
    import os

    from redres.drivers.stage2.checkpoint import Checkpoint

    def refuse(*args, **kwargs):
        raise PermissionError(errno.EPERM, "Operation not permitted")  # what an immutable folder says

    monkeypatch.setattr(os, "open", refuse)
    path = tmp_path / "run.jsonl"
    refused = r"cannot write the checkpoint .*run\.jsonl.: no permission to create files in .*"
    with pytest.raises(
        rr.FileAccessError, match=refused + r"\(its permissions, or it is immutable\); choose"
    ):
        Checkpoint(path, "fingerprint")
    assert not path.exists()
