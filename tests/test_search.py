"""Stage 2 on the paper's example: grid vs EP, executors, checkpoints."""

import json
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

import redres as rr

pytestmark = pytest.mark.slow  # stage-2 searches / whole pipelines: the full tier


@pytest.fixture(scope="module")
def grid_con(paper_con):
    return rr.search_initial_pose(paper_con, "grid", progress=False)


def test_grid_search_beats_the_papers_initial_pose(grid_con, direct_con):
    r = grid_con
    assert len(r.evaluations) == 144 and r.complete
    statuses = {e.status for e in r.evaluations}
    assert statuses <= {
        "converged",
        "infeasible start",
        "unreachable",
        "acceptable",
        "max_iter",
    }
    assert r.best.converged
    x0 = r.best.problem.task.position(0.0)
    assert np.linalg.norm(r.best.problem.robot.forward_kinematics(r.theta0) - x0) < 1e-6
    print(
        f"grid best: alpha = {r.alpha[0]:.4f} branch {r.branch}, theta0 = {np.round(r.theta0, 4)}, "
        f"Q* = {r.best.cost:.5f} (raw grid {r.best_evaluation.cost:.5f}) vs paper's {direct_con.cost:.5f}"
    )
    assert r.best.cost < 0.95 * direct_con.cost
    assert r.best.cost <= r.best_evaluation.cost


def test_ep_with_a_third_of_the_evaluations_is_within_half_a_percent(paper_con, grid_con):
    ep = rr.search_initial_pose(paper_con, "ep", evaluations=48, rng=1, progress=False)
    assert len([e for e in ep.evaluations if e.status != "unreachable"]) <= 144 // 3
    assert ep.best.cost <= 1.005 * grid_con.best.cost
    again = rr.search_initial_pose(paper_con, "ep", evaluations=48, rng=1, progress=False, refine=False)
    assert [e.cost for e in again.evaluations] == [e.cost for e in ep.evaluations]  # seeded


def test_executors_give_the_same_best_pose(paper_free):
    from dask.distributed import Client, LocalCluster

    kw = dict(method="grid", grid_points=6, progress=False, refine=False)
    serial = rr.search_initial_pose(paper_free, **kw)
    with ProcessPoolExecutor(2) as ex:
        pool = rr.search_initial_pose(paper_free, executor=ex, **kw)
    with (
        LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        dask = rr.search_initial_pose(paper_free, executor=client.get_executor(), **kw)
    for other in (pool, dask):
        np.testing.assert_allclose(other.theta0, serial.theta0, atol=1e-9)
        assert [e.cost for e in other.evaluations] == pytest.approx(
            [e.cost for e in serial.evaluations], rel=1e-9
        )


def test_interrupted_checkpointed_search_resumes_without_repeating(paper_free, tmp_path):
    path = tmp_path / "stage2.jsonl"
    seen = []

    def stop_after_five(e):
        seen.append(e)
        if len(seen) == 5:
            raise KeyboardInterrupt

    kw = dict(method="grid", grid_points=8, progress=False, refine=False, checkpoint=path)
    with pytest.warns(UserWarning, match="interrupted"):
        part = rr.search_initial_pose(paper_free, callback=stop_after_five, **kw)
    assert not part.complete and part.n_computed == 5
    assert np.isfinite(part.best.cost)  # the best so far
    assert len(path.read_text().splitlines()) == 1 + 5  # header + five evaluations
    full = rr.search_initial_pose(paper_free, **kw)
    assert full.complete and full.n_reused == 5
    assert full.n_computed + full.n_reused == len([e for e in full.evaluations if e.status != "unreachable"])
    keys = [(d["branch"], d["alpha"][0]) for d in map(json.loads, path.read_text().splitlines()[1:])]
    assert len(keys) == len(set(keys))  # nothing computed twice


def test_corrupt_checkpoint_lines_are_skipped_and_reported(paper_free, tmp_path):
    path = tmp_path / "c.jsonl"
    kw = dict(method="grid", grid_points=4, progress=False, refine=False, checkpoint=path)
    rr.search_initial_pose(paper_free, **kw)
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], lines[1], "{not json", lines[2][: len(lines[2]) // 2]]))
    with pytest.warns(UserWarning, match="corrupt or truncated"):
        again = rr.search_initial_pose(paper_free, **kw)
    assert again.n_reused == 1


def test_checkpoint_of_another_problem_is_refused(paper_free, paper_con, tmp_path):
    path = tmp_path / "c.jsonl"
    rr.search_initial_pose(paper_free, "grid", grid_points=2, progress=False, refine=False, checkpoint=path)
    with pytest.raises(rr.FileFormatError, match="another problem"):
        rr.search_initial_pose(paper_con, "grid", grid_points=2, progress=False, checkpoint=path)


def test_indirect_solver_and_its_gradient_refinement(paper_free):
    r = rr.search_initial_pose(paper_free, "grid", grid_points=6, solver="indirect", progress=False)
    assert r.best.label == "indirect:lbfgs"
    assert r.best.cost <= r.best_evaluation.cost
    assert abs(rr.initial_pose_gradient(r.best)[0]) < abs(
        rr.initial_pose_gradient(
            rr.solve_indirect(paper_free.replace(theta0=r.best_evaluation.theta0), "lbfgs")
        )[0]
    )


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        (dict(method="anneal"), "unknown method 'anneal'; choose one of: grid, ep, cma"),
        (dict(method="cma"), "n - m >= 2"),
        (dict(solver="qp"), "unknown solver"),
        (dict(budget=1), "budget"),
        (dict(executor="pool"), "Executor"),
    ],
)
def test_bad_options(paper_free, kw, message):
    with pytest.raises(rr.InvalidOptionError, match=message):
        rr.search_initial_pose(paper_free, **kw)


def _dies_in_a_worker(problem, fingerprint, solver, theta0, guess_v, options):
    import os

    if os.getpid() != PARENT_PID and theta0[0] > 0:
        os._exit(3)  # a worker killed mid-solve
    return ORIGINAL_SOLVE(problem, fingerprint, solver, theta0, guess_v, options)


PARENT_PID = __import__("os").getpid()
ORIGINAL_SOLVE = __import__("redres.drivers.stage2.runner", fromlist=["solve_task"]).solve_task


def test_a_dead_worker_is_reported_and_its_alpha_retried(paper_free, monkeypatch):
    import multiprocessing

    import redres.drivers.stage2.runner

    monkeypatch.setattr(redres.drivers.stage2.runner, "solve_task", _dies_in_a_worker)
    serial = rr.search_initial_pose(paper_free, "grid", grid_points=4, progress=False, refine=False)
    with (
        ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("fork")) as ex,
        pytest.warns(UserWarning, match="worker died"),
    ):
        res = rr.search_initial_pose(
            paper_free, "grid", grid_points=4, progress=False, refine=False, executor=ex
        )
    assert res.complete and res.retried >= 1 and not res.failures
    assert [e.cost for e in res.evaluations] == pytest.approx([e.cost for e in serial.evaluations], rel=1e-9)


def test_cma_over_two_degrees_of_redundancy():
    pytest.importorskip("cma")
    p = rr.examples.planar_problem(4, N=20)
    res = rr.search_initial_pose(p, "cma", evaluations=12, rng=0, progress=False)
    assert res.best.converged and res.alpha.shape == (2,)
    assert res.best.cost <= rr.solve_direct(p).cost
    x0 = p.task.position(0.0)
    assert (
        max(abs(p.robot.forward_kinematics(e.theta0) - x0).max() for e in res.evaluations if e.theta0) < 1e-10
    )


def test_a_worker_process_ignores_joint_limit_warnings_as_the_search_does(paper_con):
    """In a worker (a fingerprint given) a start outside the limits is recorded, not warned about."""
    import warnings

    from redres.drivers.stage2.runner import worker_problem

    th = np.asarray(paper_con.theta0, float)
    lo, hi = th - 1.0, th + 1.0
    hi[0] = th[0] - 0.1  # the start pose is past joint 1's upper limit
    with pytest.warns(rr.JointLimitWarning):  # its default start pose is past the limit too
        pb = paper_con.replace(joint_limits=(lo, hi))
    assert worker_problem(pb, None) is pb
    with pytest.warns(rr.JointLimitWarning, match="joint1 at"):
        pb.start_pose(th)
    with warnings.catch_warnings(record=True) as seen:  # restores the filters afterwards
        warnings.simplefilter("always")
        worker_problem(pb, pb.fingerprint()).start_pose(th)
    assert not [w for w in seen if issubclass(w.category, rr.JointLimitWarning)]


def test_the_progress_bar_counts_every_evaluation_and_ends_full(capsys):
    """Skipped starts (outside the limits) and solved ones are each one step; a completed search's
    bar ends at 100 % (0.4 ended a sweep at "10/48 [21%]")."""
    pytest.importorskip("tqdm")
    res = rr.search_initial_pose(rr.examples.paper_problem(N=30), "grid", grid_points=12, progress=True)
    last = capsys.readouterr().err.replace("\r", "\n").strip().splitlines()[-1]
    n = len(res.evaluations)
    assert any(e.status == "infeasible start" for e in res.evaluations)  # some were skipped
    assert f"{n}/{n}" in last and "100%" in last, last
