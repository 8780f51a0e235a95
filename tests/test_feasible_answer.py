"""The answer is a motion the arm can run: globally best, feasible, continuous across the cycle."""

import json
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import redres as rr
from redres.drivers.stage2.auto import choose_method

SCAN = Path(__file__).parent / "data" / "panda_pose_scan.json"


# -- stage 2 returns the best feasible motion ------------------------------------------------
@pytest.mark.slow  # a sweep, its refinement and the finish of three candidates, ~10–30 s
def test_the_default_search_of_the_paper_example_returns_the_feasible_optimum():
    pb = rr.examples.paper_problem(True)
    res = rr.search_initial_pose(pb, progress=False)
    assert res.method == "sweep"  # auto: a self-motion curve
    assert res.feasible and res.best.feasible and res.best.problem is pb and res.unmet is None
    # the penalized optimum beside it breaks a limit (measured: 5.8e-3 rad/s over a rate limit)
    assert not res.penalized.feasible and res.penalized.cost < res.best.cost
    assert res.best_origin in ("penalties", "hard")
    hard = rr.solve_direct(pb, theta0=res.theta0, constraints="hard", initial_guess=res.best.v)
    assert hard.feasible
    # measured: 2.0259913 (the answer) and 2.0260138 (hard constraints from its pose)
    assert abs(res.best.cost - hard.cost) <= 5e-4 * hard.cost
    assert res.summary()["feasible"] and res.summary()["best_origin"] == res.best_origin


@pytest.mark.slow  # the Panda pose sweep with compiled kernels, ~20–60 s
def test_the_panda_pose_tasks_default_search_is_feasible_and_as_good_as_the_dense_scan():
    scan = json.loads(SCAN.read_text())
    res = rr.search_initial_pose(rr.examples.panda_pose_problem(), progress=False)
    assert res.method == "sweep" and res.feasible
    assert res.best.cost <= (1 + 5e-3) * scan["best"]["cost"]


def test_the_auto_method_follows_the_manifold():
    paper = rr.SelfMotionManifold(rr.examples.paper_problem())
    planar = rr.SelfMotionManifold(rr.examples.planar_problem(4, N=10))
    assert choose_method(paper, True) == "sweep"
    assert choose_method(planar, True) == "multistart" and choose_method(planar, False) == "ep"


def test_a_joint_that_moves_no_task_point_is_not_searched():
    """A wrist roll about an axis through the task point: its start value changes no cost."""
    arm = rr.SerialChain.from_dh(
        a=[0.0, 0.4, 0.3, 0.0], d=[0.3, 0.0, 0.0, 0.1], alpha=[np.pi / 2, 0.0, 0.0, 0.0]
    )  # joint 4 turns about the z axis that ends at the flange: it moves no task point
    x0 = arm.forward_kinematics(np.array([0.2, 0.4, -0.3, 0.0]))
    circle = rr.Circle(center=x0, radius=0.05, normal=(1.0, 0.0, 0.0))
    task = rr.Circle(center=2 * x0 - circle.position(0.0), radius=0.05, normal=(1.0, 0.0, 0.0))
    pb = rr.Problem(arm, task, theta0=[0.2, 0.4, -0.3, 0.0], tf=1.0, N=10)
    man = rr.SelfMotionManifold(pb)
    assert man.idle == (3,) and man.dim == 0  # n − m = 1, all of it the idle joint
    res = rr.search_initial_pose(pb, progress=False, manifold=man)
    assert len(res.evaluations) == 1 and res.method == "grid"
    with pytest.raises(rr.InvalidOptionError, match="nothing to search"):
        rr.search_initial_pose(pb, "ep", progress=False, manifold=man)


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
def test_a_search_estimated_long_says_so_before_it_starts():
    pb = rr.examples.planar_problem(4, N=10)

    def stop(_):
        raise KeyboardInterrupt

    with pytest.warns(UserWarning, match=r"asks for 10,000 stage-1 solves, estimated"):
        res = rr.search_initial_pose(pb, "grid", grid_points=100, progress=False, callback=stop)
    assert not res.complete


# -- solve_feasible on real arms -----------------------------------------------------------
def test_solve_feasible_never_returns_a_round_worse_than_its_best():
    """A solver whose later rounds return the pseudoinverse motion (worse): the first round wins."""
    pb = rr.examples.paper_problem(N=25, boundary="natural", velocity_limits=None)
    spec = rr.get_solver("direct")
    calls = []

    def worse_after_the_first(problem, **options):
        calls.append(1)
        if len(calls) > 1:
            options["initial_guess"], options["max_iter"] = None, 0  # v = 0: through the obstacle
        return spec.solve(problem, **options)

    rr.register_solver(replace(spec, name="worsening", solve=worse_after_the_first))
    sol = rr.solve_feasible(pb, "worsening", hard=False)
    rounds = sol.extras["continuation"]
    assert len(rounds) >= 2 and rounds[1]["worst_violation"] > rounds[0]["worst_violation"]
    assert sol.extras["cost_at_start_weights"] == rounds[0]["cost_at_start_weights"]
    assert sol.extras["continuation_stop"] == "worsened"  # not four rounds of it


@pytest.mark.slow  # continuation and the hard fallback, ~10 s
def test_solve_feasible_falls_back_on_hard_constraints_and_says_so():
    """A disc that the end of link 2 must leave: the penalties alone stall, hard constraints meet it."""
    pb = rr.examples.paper_problem(N=40, velocity_limits=None, boundary="natural")
    sol = rr.solve_feasible(pb, max_rounds=2)
    assert sol.feasible and sol.extras["feasible_by"] in ("penalties", "hard")
    assert "feasible: the verdict holds" in sol.message


# -- constraints in their own units ----------------------------------------------------------
def test_obstacle_penalties_mean_the_same_on_a_scaled_work_cell():
    """The depth over the obstacle scale (a share of the reach) is the same number on a 3 m arm and a
    0.3 m wrist doing the same motion; the paper's R² − d² is 100 times smaller on the wrist."""

    def cell(scale, penalty):
        arm = rr.PlanarArm([1.0 * scale, 0.8 * scale, 0.6 * scale])
        task = rr.Circle(center=(1.2 * scale, 0.3 * scale), radius=0.3 * scale, period=1.0)
        ob = rr.SphereObstacle((1.0 * scale, 1.0 * scale), 0.4 * scale, point="joint3", name="ball")
        return rr.Problem(arm, task, N=10, obstacles=[ob], obstacle_penalty=penalty, boundary="natural")

    th = np.array([0.3, 1.2, -0.8])  # joint3 inside the ball
    r = {
        (s, f): float(np.array(cell(s, f).model.state_constraints(th)).ravel()[-1])
        for s in (3.0, 0.3)
        for f in ("depth", "paper")
    }
    assert r[3.0, "depth"] == pytest.approx(r[0.3, "depth"], rel=1e-12) and r[3.0, "depth"] > 0
    assert r[3.0, "paper"] == pytest.approx(100 * r[0.3, "paper"], rel=1e-12)
    assert cell(3.0, "depth").obstacle_scale == pytest.approx(0.1 * 2.4 * 3.0)
    with pytest.raises(rr.InvalidProblemError, match="obstacle_penalty='paper'"):
        cell(1.0, "paper").replace(obstacles=[rr.HalfSpaceObstacle((0.0, 1.0), 0.0)], capsules=[])


def test_the_presets_keep_the_papers_formulation():
    pb = rr.examples.paper_problem()
    assert pb.boundary == "periodic-positions" and pb.obstacle_penalty == "paper"
    assert rr.solve_direct(pb).cost == pytest.approx(2.2855713304, rel=1e-9)  # the pinned Q*


# -- a cycle a controller can repeat ---------------------------------------------------------
@pytest.fixture(scope="module")
def cycle():
    return rr.solve_direct(rr.examples.panda_problem(N=20, boundary="periodic"))


def test_a_periodic_cycle_closes_its_joint_rates(cycle):
    pb = cycle.problem
    check = cycle.verdict["rate_periodicity"]
    assert check.passed and check.value <= 1e-3 and check.unit == "rad/s"
    # independently: the rates where the cycle ends and where it starts again
    end = pb.model.sample(cycle.theta, cycle.v, [pb.tf]).rate[0]
    begin = pb.model.sample(cycle.theta, cycle.v, [pb.t0]).rate[0]
    assert np.abs(end - begin).max() <= 1e-3
    # the paper's boundary leaves them open (measured: 0.65 rad/s)
    paper = rr.solve_direct(pb.replace(boundary="periodic-positions"))
    jump = paper.problem.model.sample(paper.theta, paper.v, [pb.tf, pb.t0]).rate
    assert np.abs(jump[0] - jump[1]).max() > 0.1 and "rate_periodicity" not in paper.verdict


def test_two_cycles_sampled_are_continuous_in_the_rates(cycle):
    traj = cycle.sample(rate=200.0, cycles=2)
    k = int(np.flatnonzero(np.isclose(traj.t, cycle.problem.tf))[0])
    # across the seam the rates change by what the accelerations give over one sample, nothing more
    seam = np.abs(traj.qd[k] - traj.qd[k - 1]).max()
    inside = np.abs(np.diff(traj.qd[:k], axis=0)).max()
    assert seam <= 1.5 * inside


def test_an_exact_cycle_closes_positions_and_rates():
    sol = rr.solve_direct(rr.examples.paper_problem(N=20, boundary="periodic"), closure="exact")
    assert sol.verdict["periodicity"].value < 1e-9 and sol.verdict["rate_periodicity"].value < 1e-9


def test_the_verdict_of_a_search_evaluation_is_recorded():
    pb = rr.examples.paper_problem(N=20)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = rr.search_initial_pose(pb, "grid", grid_points=4, progress=False, refine=False, finish=False)
    solved = [e for e in res.evaluations if e.iterations > 0]
    assert solved and all(isinstance(e.feasible, bool) and e.violation >= 0 for e in solved)
    assert all(e.feasible == (e.violation <= 1) for e in solved)
