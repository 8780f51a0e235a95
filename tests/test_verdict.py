"""The verdict on a Solution (issue 12, item 1) and constraints held by continuation (item 2).

Every case below said ``success=True`` before the verdict (the solver converged) although the
motion is wrong; the numbers in the comments were measured.
"""

import json
import math

import casadi as ca
import numpy as np
import pytest

import redres as rr
from redres.drivers.feasible import solve_feasible
from redres.results.verdict import Tolerances, judge

ARM = rr.PlanarArm([1.0, 1.0, 1.0])
SMALL_CIRCLE = rr.Circle((1.5, 0.0), 0.2)  # starts at (1.7, 0)
POSE = [-1.3041, 1.3701, 1.0507]  # on the small circle's start (projected by the Problem)


def small(**changes) -> rr.Problem:
    """The small circle in the paper's formulation (the cycle closes in positions only)."""
    base = {"robot": ARM, "task": SMALL_CIRCLE, "theta0": POSE, "N": 20, "boundary": "periodic-positions"}
    return rr.Problem(**(base | changes))


# -- tolerances ------------------------------------------------------------------------------
def test_tolerances_have_documented_defaults_and_are_validated():
    assert rr.Tolerances is Tolerances and rr.solve_feasible is solve_feasible
    t = Tolerances()
    assert t.as_dict() == {
        "joint_limits": 1e-3,
        "velocity_limits": 1e-3,
        "obstacles": 1e-3,
        "tracking": 1e-3,
        "orientation": 1e-3,
        "axis": 1e-3,
        "periodicity": 1e-3,
        "rate_periodicity": 1e-3,
        "acceleration_limits": 1e-3,
        "joint_step": math.inf,  # measured on a path from waypoints, judged only when given
    }
    assert Tolerances.of(None) == t and Tolerances.of(t) is t
    assert Tolerances.of({"tracking": 0.01}).tracking == 0.01
    assert Tolerances(periodicity=math.inf).periodicity == math.inf  # inf switches a check off
    with pytest.raises(rr.InvalidOptionError, match=r"unknown tolerance.*'trackin'.*choose from"):
        Tolerances.of({"trackin": 0.01})
    for bad in (-1e-3, float("nan"), "x", True):
        with pytest.raises(rr.InvalidOptionError, match="tracking must be a number >= 0"):
            Tolerances(tracking=bad)
    with pytest.raises(rr.InvalidOptionError, match="tolerances must be"):
        Tolerances.of(1e-3)


def test_tolerances_are_set_per_solve_and_kept_on_the_solution():
    pb = small(N=5)
    sol = rr.solve_direct(pb, tolerances={"tracking": 1e-6})
    assert sol.tolerances == Tolerances(tracking=1e-6)
    # measured: tracking 4.4e-4 at N = 5: fine at 1e-3, not at 1e-6
    assert sol.converged and not sol.success and [c.name for c in sol.verdict.failed] == ["tracking"]
    assert sol.check().feasible and sol.check()["tracking"].value == sol.verdict["tracking"].value
    sol.tolerances = Tolerances()  # re-judged at once
    assert sol.success
    ind = rr.solve_indirect(pb, "lbfgs", tolerances=Tolerances(tracking=1e-6))
    assert ind.tolerances.tracking == 1e-6 and not ind.feasible
    with pytest.raises(rr.InvalidOptionError, match="unknown tolerance"):
        rr.solve_direct(pb, tolerances={"rate": 1.0})


# -- the cases that said success=True --------------------------------------------------------
@pytest.mark.parametrize(("N", "tracking"), [(1, 0.4085), (2, 0.02065), (3, 0.005685)])
def test_a_small_circle_on_one_to_three_intervals_is_not_a_success(N, tracking):
    sol = rr.solve_direct(small(N=N))
    assert sol.converged and sol.status == "converged"  # IPOPT is happy ...
    assert not sol.feasible and not sol.success  # ... the motion misses the circle
    check = sol.verdict["tracking"]
    assert check.value == pytest.approx(tracking, rel=1e-2) and not check.passed
    assert check.unit == "length units" and check.time is not None and check.time > 0
    # the periodic cycle does not close either on so coarse a grid (0.26 rad at N = 1)
    assert not sol.verdict["periodicity"].passed
    assert "FAILED tracking" in str(sol.verdict)


def test_the_same_circle_on_a_fine_enough_grid_is_a_success():
    sol = rr.solve_direct(small(N=10))
    assert sol.success and sol.feasible and sol.verdict.failed == []
    assert sol.verdict["tracking"].value < 1e-4  # measured 2.2e-5
    assert str(sol.verdict).startswith("feasible: all 2 checks within tolerance")


def test_a_task_with_a_step_is_not_tracked():
    step = rr.Task(lambda t: ca.vertcat(1.7, ca.if_else(t < 0.5, 0.0, 0.3)), name="step")
    sol = rr.solve_direct(small(task=step, boundary="natural"))
    assert sol.converged and not sol.success
    check = sol.verdict["tracking"]
    assert check.value == pytest.approx(0.3, abs=1e-9) and check.time == pytest.approx(0.5)
    assert "tracking 0.3 length units > 0.001 (first at t = 0.5 s" in str(sol.verdict)


@pytest.mark.parametrize(
    "obstacle",
    [
        rr.SphereObstacle((0.0, 0.0), 0.3, point="joint1", name="base"),
        rr.SegmentObstacle((0.0, 0.0), 0.3, points=("joint1", "joint2"), name="base"),
    ],
    ids=["point", "segment"],
)
def test_an_obstacle_around_the_base_is_always_violated(obstacle):
    sol = rr.solve_direct(small(obstacles=[obstacle]))
    assert sol.converged and not sol.success
    check = sol.verdict["base"]
    # the base point (and the first link's start) sits at the center: depth = R everywhere
    assert check.value == pytest.approx(0.3, abs=1e-12) and check.at_nodes == pytest.approx(0.3, abs=1e-12)
    assert check.time == 0.0 and check.unit == "length units" and check.kind == "obstacles"
    assert [c.name for c in sol.verdict.failed] == ["base"]


def test_an_obstacle_that_covers_the_task_is_reported_as_a_depth():
    cover = rr.SphereObstacle((1.5, 0.0), 0.5, point="ee", name="cover")
    sol = rr.solve_direct(small(obstacles=[cover], state_penalty_weights=1.0))
    assert sol.converged and not sol.success
    # the end effector follows the circle of radius 0.2 inside the disc of radius 0.5
    assert sol.verdict["cover"].value == pytest.approx(0.3, abs=1e-5)
    # violations() reports the same depth; the penalty's residual R² − d² is 0.25 − 0.04 = 0.21 there
    assert sol.violations()["cover"] == sol.verdict["cover"].value
    th = ca.SX.sym("theta", 3)
    residual = ca.Function("r", [th], [cover.residual(ARM, th)])
    assert max(float(residual(q)) for q in sol.theta) == pytest.approx(0.21, abs=1e-5)


def test_the_paper_example_with_its_fixed_penalties_is_not_feasible(direct_con, paper_con):
    assert direct_con.converged and not direct_con.success
    v = direct_con.verdict
    assert [c.name for c in v.failed] == ["joint_limits", "r7", "velocity_limits"]
    # measured: 5.9e-3 rad, 8.3e-3 length units, 0.108 rad/s; tracking 3e-8, periodicity 8.4e-4
    assert v["joint_limits"].value == pytest.approx(5.88e-3, rel=1e-2)
    assert v["r7"].value == pytest.approx(8.32e-3, rel=1e-2)
    assert v["velocity_limits"].value == pytest.approx(0.108, rel=1e-2)
    assert v["tracking"].passed and v["periodicity"].passed
    assert v["joint_limits"].detail == "joint1 lower" and v["r7"].detail == "point link2_end"
    # violations() gives the verdict's numbers under the same names: rad, the depth, rad/s
    raw = direct_con.violations()
    assert raw == {k: v[k].value for k in ("joint_limits", "r7", "velocity_limits")}
    # the report names each failed check with value, tolerance and first time
    text = str(v)
    assert text.startswith("infeasible: 3 of 5 checks failed")
    assert "FAILED velocity_limits 0.108 rad/s > 0.001 (first at t = " in text
    assert "passed periodicity" in text


def test_looser_tolerances_accept_the_paper_example(direct_con):
    loose = direct_con.check({"joint_limits": 0.01, "obstacles": 0.01, "velocity_limits": 0.2})
    assert loose.feasible and not direct_con.feasible  # the solution's own tolerances are unchanged


def test_judge_measures_a_motion_given_by_hand():
    pb = small(N=4)
    sol = rr.Solution.from_controls(
        pb, np.zeros((5, 1)), converged=True, status="converged", message="", solver="x"
    )
    theta = sol.theta.copy()
    theta[:, 0] += 0.05  # the whole arm turned about the base: the end effector 1.7 * 0.05 off at t = 0
    v = judge(pb, theta, sol.v)
    assert v["tracking"].at_nodes == pytest.approx(2 * 1.7 * np.sin(0.025), rel=1e-3)
    assert v["tracking"].time == 0.0
    assert "orientation" not in v  # a position task has no orientation check
    with pytest.raises(KeyError, match="no check 'orientation'"):
        v["orientation"]


@pytest.mark.slow  # the Panda's pose model builds in ~3 s, its verdict sampler in ~1 s
def test_a_pose_task_has_an_orientation_check_in_radians():
    pb = rr.examples.panda_pose_problem(N=5)
    sol = rr.Solution.from_controls(
        pb, np.zeros((6, 1)), converged=True, status="converged", message="", solver="x"
    )
    theta = sol.theta.copy()
    theta[:, 6] += 0.1  # the flange turned about its own axis: orientation off by 0.1 rad, position not
    v = judge(pb, theta, sol.v)
    ori = v["orientation"]
    assert ori.unit == "rad" and ori.time == 0.0
    # at the nodes it is the angle of R_d Rᵀ, computed here independently
    angles = [
        np.arccos(np.clip((np.trace(pb.task.rotation(t) @ pb.robot.rotation(th).T) - 1) / 2, -1, 1))
        for t, th in zip(pb.t, theta, strict=True)
    ]
    assert ori.at_nodes == pytest.approx(max(angles), rel=1e-6)
    assert ori.at_nodes == pytest.approx(0.1, abs=2e-3)
    assert v["tracking"].at_nodes < 1e-9 + sol.verdict["tracking"].at_nodes


# -- reports ---------------------------------------------------------------------------------
def test_summary_repr_and_compare_show_the_verdict(direct_con, paper_con):
    s = direct_con.summary()
    json.dumps(s)
    assert s["success"] is False and s["converged"] is True and s["feasible"] is False
    assert s["verdict"]["failed"] == ["joint_limits", "r7", "velocity_limits"]
    assert s["verdict"]["checks"]["r7"]["unit"] == "length units"
    assert s["tolerances"]["tracking"] == 1e-3
    assert (
        "success=False, feasible=False (failed: joint_limits, r7, velocity_limits), converged=True"
        in repr(direct_con)
    )
    loose = rr.solve_direct(
        paper_con, tolerances={"joint_limits": 0.01, "obstacles": 0.01, "velocity_limits": 0.2}
    )
    cmp = rr.compare(direct_con, loose)
    rows = {q: (a, b) for q, a, b in cmp.rows}
    assert rows["feasible (verdict)"] == ("False", "True") and rows["success"] == ("False", "True")
    assert rows["failed checks"] == ("joint_limits, r7, velocity_limits", "-")
    assert rows["violation: r7 [length units]"][0] == direct_con.verdict["r7"].value
    assert rows["periodicity error [rad]"][0] == direct_con.periodicity_error
    assert "feasible (verdict)" in str(cmp)


def test_saved_files_keep_the_verdict_and_a_loaded_file_needs_its_problem(tmp_path, direct_con, paper_con):
    path = direct_con.save(tmp_path / "run.npz")
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
    assert meta["success"] is False and meta["converged"] is True and meta["tolerances"]["obstacles"] == 1e-3
    back = rr.Solution.load(path, paper_con)
    assert back.verdict.values() == direct_con.verdict.values() and not back.success
    bare = rr.Solution.load(path)
    assert "success=? (no problem attached)" in repr(bare)
    assert bare.summary()["success"] is None
    with pytest.raises(rr.FileFormatError, match="no problem attached"):
        bare.success  # noqa: B018


# -- continuation ----------------------------------------------------------------------------
def test_continuation_raises_the_penalties_until_the_verdict_holds():
    # the paper's arm without rate limits and without the cycle (N = 25): the state penalties
    # alone, raised 10x per round
    pb = rr.examples.paper_problem(N=25, boundary="natural", velocity_limits=None)
    assert not rr.solve_direct(pb).feasible
    sol = solve_feasible(pb)
    rounds = sol.extras["continuation"]
    assert sol.extras["continuation_stop"] == "feasible" and sol.success
    # measured: joint limits 7.8e-3, 3.9e-3, 3.2e-4, 5.4e-4 rad; r7 1.0e-2, 3.1e-3, 1.4e-3, 9.1e-4
    assert [r["round"] for r in rounds] == [1, 2, 3, 4]
    assert [r["state_penalty_weights"][-1] for r in rounds] == [100.0, 1e3, 1e4, 1e5]
    assert rounds[-1]["state_penalty_weights"][0] == 1e4  # the joint limits held from round 3 on
    assert rounds[0]["violations"]["r7"] > 1e-2 > 1e-3 > rounds[-1]["violations"]["r7"]
    assert rounds[-1]["failed"] == [] and rounds[0]["failed"] == ["joint_limits", "r7"]
    assert rounds[0]["cost"] < rounds[-1]["cost"]  # Q* of each round's own weights
    assert rounds[0]["cost_at_start_weights"] == rounds[0]["cost"]
    assert rounds[0]["cost"] < rounds[-1]["cost_at_start_weights"] < rounds[-1]["cost"]
    assert sol.iterations == sum(r["iterations"] for r in rounds)
    assert (
        sol.problem.state_penalty_weights[-1] == 1e5 and "the verdict holds after 4 round(s)" in sol.message
    )


def test_continuation_stops_when_no_weight_acts_on_the_failed_check():
    pb = small(N=2, boundary="natural")
    for solver in ("direct", "indirect"):
        sol = solve_feasible(pb, solver)
        assert sol.extras["continuation_stop"] == "unfixable" and len(sol.extras["continuation"]) == 1
        assert not sol.success and [c.name for c in sol.verdict.failed] == ["tracking"]
        assert "refine N" in sol.message


def test_continuation_options_are_checked():
    pb = small(N=2)
    for kwargs, match in [
        ({"solver": "hard"}, "unknown solver"),
        ({"max_rounds": 0}, "max_rounds must be an integer >= 1"),
        ({"factor": 1.0}, "factor must be > 1"),
        ({"constraints": "hard"}, "keeps the penalty formulation"),
        ({"tolerances": {"x": 1}}, "unknown tolerance"),
    ]:
        with pytest.raises(rr.InvalidOptionError, match=match):
            solve_feasible(pb, **kwargs)


@pytest.mark.slow  # four direct solves at N = 100 and a capped hard solve, ~20 s
def test_continuation_on_the_paper_example_says_what_cannot_be_met():
    pb = rr.examples.paper_problem()
    sol = solve_feasible(pb, max_iter=60)  # the hard fallback capped: from this θ(0) it cannot succeed
    rounds = [r for r in sol.extras["continuation"] if r["how"] == "penalties"]
    # measured: velocity limits 0.108, 0.0995, 0.0996, 0.0996 rad/s while K_t rose 100 -> 1e5;
    # periodicity 8.4e-4, 4.5e-3, 4.1e-3, 4.1e-3 rad while K_f rose 1e3 -> 1e5; then the hard solve
    assert sol.extras["continuation_stop"] == "stalled" and len(rounds) == 4
    assert sol.extras["continuation"][-1]["how"] == "hard" and sol.extras["feasible_by"] is None
    assert rounds[-1]["velocity_penalty_weights"][0] == 1e5 and rounds[-1]["periodic_weights"][0] == 1e5
    assert sol.converged and not sol.feasible and not sol.success
    assert [c.name for c in sol.verdict.failed] == ["velocity_limits", "periodicity"]
    assert sol.verdict["velocity_limits"].value == pytest.approx(0.0996, rel=2e-2)
    assert sol.verdict["periodicity"].value == pytest.approx(4.1e-3, rel=5e-2)
    assert sol.verdict["joint_limits"].passed and sol.verdict["r7"].passed
    assert "no motion of this grid meets these together from this initial pose" in sol.message
    assert "velocity_limits 0.0996 rad/s > 0.001" in sol.message


@pytest.mark.slow  # IPOPT with the constraints at every sample instant, ~20 s
def test_hard_constraints_on_the_paper_example_leave_the_cycle_open():
    sol = rr.solve_direct(rr.examples.paper_problem(), constraints="hard")
    assert sol.converged and not sol.success
    assert [c.name for c in sol.verdict.failed] == ["periodicity"]
    assert sol.verdict["periodicity"].value == pytest.approx(0.0869, rel=2e-2)  # measured
