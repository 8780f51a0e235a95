"""The direct solve watched at every iteration (redres.solvers.direct.watch): a solve whose node
poses leave the problem stops with the reason, a warm start that runs away is retried from the
path-following motion, and a long solve reports its progress."""

from __future__ import annotations

import numpy as np
import pytest

import redres as rr
from redres.solvers.direct import watch


@pytest.fixture(scope="module")
def paper():
    return rr.examples.paper_problem(constraints=True, N=30)


def test_a_solve_within_bounds_is_not_stopped(paper):
    sol = rr.solve_direct(paper)
    assert sol.status == "converged" and sol.cost == pytest.approx(2.28626208, abs=1e-7)


def test_a_solve_past_the_runaway_limit_stops_with_the_reason(paper, monkeypatch):
    # the paper's optimum leaves joint 1 0.0059 rad past its lower limit: a 1e-3 rad "runaway"
    # limit stops the solve at the first iterate past it, with the joint named
    monkeypatch.setattr(watch, "RUNAWAY_JOINT", 1e-3)
    sol = rr.solve_direct(paper, phases="one")
    assert sol.status == "diverged" and not sol.converged and not sol.success
    assert "joint 1" in sol.message and "past its limit" in sol.message
    assert sol.iterations < 30


def test_a_runaway_warm_start_is_retried_from_the_path_following_motion(paper, monkeypatch):
    calls = []
    real = watch.IterationWatch.runaway

    def runaway(self, x, g=None):
        calls.append(1)
        return "a test runaway" if len(calls) == 1 else real(self, x, g)

    monkeypatch.setattr(watch.IterationWatch, "runaway", runaway)
    guess = np.full((paper.N + 1, 1), 5.0)
    sol = rr.solve_direct(paper, initial_guess=guess, phases="one")
    assert sol.status == "converged"  # the retry from v = 0
    plain = rr.solve_direct(paper, phases="one")
    assert sol.cost == pytest.approx(plain.cost, rel=1e-9)
    # the run that was stopped counts: its iteration (the first callback is iteration 0) and seconds
    first = sol.extras["retried"]
    assert first["reason"] == "a test runaway" and first["iteration"] == 0 and first["iterations"] == 0
    assert 0 < first["seconds"] < sol.solve_time
    assert sol.iterations == plain.iterations + first["iterations"]
    assert "retried" not in plain.extras


def test_the_runaway_test_reads_joints_tracking_and_finiteness(paper):
    nlp = rr.build_direct(paper)
    w = nlp.watch
    th = paper.model.rollout(paper.theta0, np.zeros((paper.N + 1, 1)))[0].T  # on the path
    x = np.array(nlp.pack(th, np.zeros((1, paper.N + 1)), np.zeros((1, paper.N + 1)))).ravel()
    assert w.runaway(x) is None
    far = th.copy()
    far[1, 7] = paper.joint_limits[1][1] + 7.0  # joint 2, 7 rad past its upper limit
    x_far = np.array(nlp.pack(far, np.zeros((1, paper.N + 1)), np.zeros((1, paper.N + 1)))).ravel()
    assert w.runaway(x_far) == "joint 2 7 rad past its limit at node 7"
    still = np.tile(np.asarray(paper.theta0)[:, None], (1, paper.N + 1))  # the arm stands still
    x_still = np.array(nlp.pack(still, np.zeros((1, paper.N + 1)), np.zeros((1, paper.N + 1)))).ravel()
    assert w.runaway(x_still) == "the end effector 2 off the path at node 15"  # the circle's far side
    x_nan = x.copy()
    x_nan[3] = np.nan
    assert w.runaway(x_nan) == "a non-finite iterate"


def test_a_long_solve_reports_its_progress(paper, monkeypatch, capsys):
    monkeypatch.setattr(watch, "PROGRESS_AFTER", 0.0)
    monkeypatch.setattr(watch, "PROGRESS_EVERY", 0.0)
    rr.solve_direct(paper, phases="one")
    err = capsys.readouterr().err
    assert "redres: direct solve, iteration 1, objective" in err


def test_a_ctrl_c_inside_the_watch_stops_the_solve_as_a_keyboard_interrupt(paper, monkeypatch):
    import os
    import signal
    import time

    real = watch.IterationWatch._watch

    def ctrl_c(self, arg):  # the SIGINT arrives while the watch runs: its handler raises here
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.05)
        return real(self, arg)

    before = watch.interrupts()
    monkeypatch.setattr(watch.IterationWatch, "_watch", ctrl_c)
    # Python's own Ctrl-C handler, whatever this process inherited (a background job ignores
    # SIGINT) or an earlier test left installed
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            rr.solve_direct(paper, phases="one")
    finally:
        signal.signal(signal.SIGINT, inherited)
    assert watch.interrupts() == before + 1  # the watch stopped IPOPT; the solve raised it
    monkeypatch.setattr(watch.IterationWatch, "_watch", real)
    assert rr.solve_direct(paper, phases="one").status == "converged"  # the solver is fine afterwards


def test_a_search_keeps_its_solves_progress_to_itself(paper, monkeypatch, capsys):
    from redres._quiet import quiet_solves

    monkeypatch.setattr(watch, "PROGRESS_AFTER", 0.0)
    monkeypatch.setattr(watch, "PROGRESS_EVERY", 0.0)
    with quiet_solves():  # as search_initial_pose runs its solves
        rr.solve_direct(paper, phases="one")
    assert "redres: direct solve" not in capsys.readouterr().err
    free = rr.examples.paper_problem(N=20)
    rr.search_initial_pose(free, "grid", grid_points=6, progress=False, refine=False, finish=False)
    assert "redres: direct solve" not in capsys.readouterr().err
