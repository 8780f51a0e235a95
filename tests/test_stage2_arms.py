"""Stage 2 on 7-dof arms (issue 15, item 2): the sweep over every component of a self-motion curve
and the multistart over all of Γ, with the dense scan of ``panda_pose_problem()`` kept as test data.

Regenerate the scan (serial: 69 solves, 95 min on the loaded 2-core machine before the speed work
of issue 15; resumable through its checkpoint):

    python tests/test_stage2_arms.py --scan [--checkpoint scan.jsonl]
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import redres as rr
from redres.drivers.stage2 import search
from redres.drivers.stage2.manifold import wrap
from redres.drivers.stage2.methods import sweep
from redres.drivers.stage2.methods.sweep import local_minima

pytestmark = pytest.mark.slow  # stage-2 searches / whole pipelines: the full tier

SCAN = Path(__file__).parent / "data" / "panda_pose_scan.json"
#: Points per component of the dense scan (α equally spaced, α = 0 among them).
SCAN_POINTS = 64


# -- fast: the pieces, on the paper's example --------------------------------------------------
@pytest.fixture(scope="module")
def analytic(paper_con):
    return rr.SelfMotionManifold(paper_con)


def test_feasible_length_is_the_feasible_share_of_each_branch(analytic):
    for b in analytic.branches:
        ok = 0
        for a in np.linspace(-np.pi, np.pi, 360, endpoint=False):
            try:
                ok += analytic.feasible(analytic.theta(a, b))
            except rr.PoseError:
                pass
        share = ok / 360
        assert 0.1 < share < 0.5  # the joint limits and the obstacle leave a fifth of each branch
        assert analytic.feasible_length(b) == pytest.approx(2 * np.pi * share, abs=2 * np.pi / 360)
    with pytest.raises(rr.InvalidOptionError, match="unknown branch"):
        analytic.feasible_length(0)


def test_spread_poses_are_on_the_manifold_feasible_and_far_apart(analytic, paper_con):
    P = analytic.spread(8, rng=3)
    assert P.shape == (8, 3)
    np.testing.assert_allclose(P[0], paper_con.start_pose(), atol=1e-9)  # the problem's own pose first
    x0 = paper_con.task.position(0.0)
    for th in P:
        assert np.linalg.norm(paper_con.robot.forward_kinematics(th) - x0) < 1e-9
        assert analytic.feasible(th)
    # greedy farthest-point: each pose's distance to those before it never grows
    gaps = [np.linalg.norm(wrap(P[:k] - P[k], True), axis=1).min() for k in range(1, 8)]
    assert np.all(np.diff(gaps) <= 1e-12)
    assert gaps[-1] > 0.1
    np.testing.assert_array_equal(P, analytic.spread(8, rng=3))  # deterministic


def test_sweep_needs_one_dimension_and_multistart_the_direct_solver(paper_con):
    pb4 = rr.examples.planar_problem(5)
    with pytest.raises(rr.InvalidOptionError, match="n - m = 3: use 'multistart'"):
        rr.search_initial_pose(pb4, "sweep", progress=False)
    with pytest.raises(
        rr.InvalidOptionError, match="the indirect solver does not do; use a solver that does: direct"
    ):
        rr.search_initial_pose(paper_con, "multistart", solver="indirect", progress=False)


def test_multistart_fingerprint_holds_the_spread_set(analytic, paper_con):
    base = search.search_fingerprint(paper_con, "direct", analytic)
    a = search.search_fingerprint(paper_con, "direct", analytic, starts=analytic.spread(4, rng=0))
    b = search.search_fingerprint(paper_con, "direct", analytic, starts=analytic.spread(4, rng=1))
    assert len({base, a, b}) == 3
    assert a == search.search_fingerprint(paper_con, "direct", analytic, starts=analytic.spread(4, rng=0))


@pytest.fixture(scope="module")
def paper20():
    """The unconstrained paper example on 20 intervals: every pose a start, quick solves."""
    return rr.examples.paper_problem(constraints=False, N=20)


def test_sweep_walks_each_branch_in_order_and_refines_its_best_minimum(paper20):
    res = rr.search_initial_pose(paper20, "sweep", evaluations=12, progress=False)
    solved = [e for e in res.evaluations if e.status != "unreachable"]
    assert {e.branch for e in solved} == {1, -1}
    assert abs(len(solved) - 12) <= 2  # the budget, split over the two branches by reachable length
    for b in (1, -1):  # from the middle of the reachable run outwards: each next to one solved before
        alphas = [e.alpha[0] for e in solved if e.branch == b]
        step = min(np.diff(sorted(alphas)))
        for k, a in enumerate(alphas[1:], start=1):
            gap = min(min(abs(a - x), 2 * np.pi - abs(a - x)) for x in alphas[:k])  # α is an angle here
            assert gap == pytest.approx(step, rel=1e-9)
    assert res.best.cost <= res.best_evaluation.cost
    grid = rr.search_initial_pose(paper20, "grid", grid_points=12, progress=False, refine=False)
    print(f"sweep {res.best.cost:.6f} (raw {res.best_evaluation.cost:.6f}), grid-24 {grid.best.cost:.6f}")
    assert res.best.cost < res.best_evaluation.cost  # the free-pose refinement of the best minimum
    assert res.best.cost < grid.best.cost


def test_an_interrupted_multistart_resumes_from_its_checkpoint(paper20, tmp_path):
    path = tmp_path / "ms.jsonl"
    seen = []

    def stop_after_two(e):
        seen.append(e)
        if len(seen) == 2:
            raise KeyboardInterrupt

    kw = dict(starts=3, progress=False, checkpoint=path)
    with pytest.warns(UserWarning, match="interrupted"):
        part = rr.search_initial_pose(paper20, "multistart", callback=stop_after_two, **kw)
    assert not part.complete and part.n_computed == 2
    assert len(path.read_text().splitlines()) == 1 + 2
    full = rr.search_initial_pose(paper20, "multistart", **kw)
    assert (full.n_reused, full.n_computed) == (2, 1) and full.complete
    fresh = rr.search_initial_pose(paper20, "multistart", starts=3, progress=False)
    assert [e.cost for e in full.evaluations] == pytest.approx([e.cost for e in fresh.evaluations], rel=1e-9)
    assert [e.alpha for e in full.evaluations] == [(0.0,), (1.0,), (2.0,)]
    # each evaluation's θ(t₀) is the refined pose: its controls integrate from there to its cost
    e = full.evaluations[1]
    info = dict(converged=True, status="converged", message="", solver="test")
    sol = rr.Solution.from_controls(paper20, np.asarray(e.v), theta0=np.asarray(e.theta0), **info)
    assert sol.cost == pytest.approx(e.cost, rel=1e-9)
    assert full.best.cost == pytest.approx(min(e.cost for e in full.evaluations), rel=1e-12)
    with pytest.raises(rr.FileFormatError, match="another problem"):  # another spread set
        rr.search_initial_pose(paper20, "multistart", starts=3, rng=1, progress=False, checkpoint=path)


# -- the dense scan of panda_pose_problem() ----------------------------------------------------
def make_scan(checkpoint: str | None = None, path: Path = SCAN) -> dict:
    """The dense scan: SCAN_POINTS α per component, each solve warm-started from its neighbour.

    ``search_initial_pose(method="grid", batch_size=1)`` on the problem's own N walks each
    component in order of α (a batch of one: the runner warm-starts each solve from the nearest
    α solved before it on the same component). Infeasible starts are recorded, not solved (the
    search's default with state penalties). Serial, so that the recorded solve times are those
    of one core.
    """
    t_start = time.perf_counter()
    pb = rr.examples.panda_pose_problem()
    manifold = rr.SelfMotionManifold(pb)
    t_manifold = time.perf_counter() - t_start
    res = rr.search_initial_pose(
        pb,
        "grid",
        grid_points=SCAN_POINTS,
        batch_size=1,
        refine=False,
        progress=False,
        manifold=manifold,
        checkpoint=checkpoint,
    )
    seconds = {"manifold": t_manifold, "scan": time.perf_counter() - t_start, "reused": res.n_reused}
    return scan_data(pb, manifold, res.evaluations, seconds, path)


def scan_data(pb, manifold, evaluations, seconds: dict, path: Path = SCAN, **notes) -> dict:
    """Write the scan's JSON: every point, the best, and the free-initial-pose refinement of the
    local minima within ``SWEEP_REFINE_WITHIN`` of the best (as the sweep refines them)."""
    refined = []
    minima = local_minima(evaluations)
    for e in [e for e in minima if e.cost <= (1 + sweep.SWEEP_REFINE_WITHIN) * minima[0].cost][:3]:
        t = time.perf_counter()
        r = rr.solve_direct(
            pb, theta0=e.theta0, free_initial_pose=True, initial_guess=np.asarray(e.v), max_iter=300
        )
        refined.append(
            {"from_alpha": e.alpha[0], "from_component": e.branch, "from_cost": e.cost}
            | {"cost": r.cost, "success": r.converged, "status": r.status, "iterations": r.iterations}
            | {"theta0": r.theta[0].tolist(), "v": r.v.tolist(), "seconds": time.perf_counter() - t}
        )
    fin = lambda x: x if np.isfinite(x) else None
    best = min((e for e in evaluations if np.isfinite(e.cost)), key=lambda e: e.cost)
    data = {
        "problem": "redres.examples.panda_pose_problem()",
        "N": pb.N,
        "fingerprint": pb.fingerprint(),
        "redres_version": rr.__version__,
        "points_per_component": SCAN_POINTS,
        "warm_start": "each solve from its neighbour along the component (grid, batch_size=1)",
        "component_lengths": [c.length for c in manifold.components],
        "feasible_lengths": [manifold.feasible_length(b) for b in manifold.branches],
        "seconds": seconds,
        **notes,
        "best": {"alpha": best.alpha[0], "component": best.branch, "cost": best.cost},
        "refined_local_minima": refined,
        "points": [
            {
                "alpha": e.alpha[0],
                "component": e.branch,
                "cost": fin(e.cost),
                "status": e.status,
                "success": e.converged,
                "iterations": e.iterations,
                "solve_time": e.solve_time,
                "theta0": list(e.theta0),
                "v": e.v,
            }
            for e in evaluations
        ],
    }
    path.write_text(json.dumps(data) + "\n")
    return data


@pytest.fixture(scope="module")
def scan():
    """The kept scan, checked against today's model: its best points' controls, integrated from
    their poses, must give their costs (to 1e-9), whatever the fingerprint (it hashes the
    symbolic graphs, which a refactor changes without changing a number)."""
    if not SCAN.exists():  # the dense scan takes ~1 h on 2 cores; issue 15 stays open until it is kept
        pytest.skip(f"{SCAN.name} not computed yet: `python tests/test_stage2_arms.py --scan`")
    data = json.loads(SCAN.read_text())
    pb = rr.examples.panda_pose_problem()
    solved = sorted((p for p in data["points"] if p["cost"] is not None), key=lambda p: p["cost"])
    info = dict(converged=True, status="converged", message="", solver="scan")
    for p in solved[:2] + solved[-1:]:
        sol = rr.Solution.from_controls(pb, np.asarray(p["v"]), theta0=np.asarray(p["theta0"]), **info)
        if abs(sol.cost - p["cost"]) > 1e-9 * p["cost"]:
            pytest.fail(
                f"{SCAN.name} no longer matches panda_pose_problem() (fingerprint {data['fingerprint']}, "
                f"now {pb.fingerprint()}): a kept point costs {sol.cost:.12g}, not {p['cost']:.12g}; "
                "regenerate it with `python tests/test_stage2_arms.py --scan`"
            )
    return data


def test_the_scan_covers_every_component_of_the_curve(scan):
    pts = scan["points"]
    assert len(scan["component_lengths"]) == 8
    for b in range(8):
        assert sum(p["component"] == b for p in pts) == SCAN_POINTS
    solved = [p for p in pts if p["cost"] is not None]
    # only two of the eight components (the shoulder flips) have poses inside the joint limits
    assert {p["component"] for p in solved} == {b for b, L in enumerate(scan["feasible_lengths"]) if L > 0}
    assert all(p["status"] == "infeasible start" for p in pts if p["cost"] is None)
    assert scan["best"]["cost"] == min(p["cost"] for p in solved)


@pytest.mark.slow
def test_sweep_finds_the_dense_scans_best_within_half_a_percent(scan):
    """Started from the worse shoulder flip (component 6 of the scan: Q* ≈ 837 all along it).

    From the problem's own pose the sweep holds the scan's best point itself (α = 0 of
    component 0 is that pose); from a pose on component 6 (same task, same Q* landscape: the
    fingerprint leaves θ(t₀) out) it must find the other component and its best basin.
    """
    pts = [p for p in scan["points"] if p["component"] == 6 and p["cost"] is not None]
    pb = rr.examples.panda_pose_problem().replace(theta0=pts[len(pts) // 2]["theta0"])
    t = time.perf_counter()
    with ThreadPoolExecutor(2) as ex:
        res = rr.search_initial_pose(pb, "sweep", executor=ex, progress=False)
    elapsed = time.perf_counter() - t
    solved = [e for e in res.evaluations if e.iterations > 0]
    print(
        f"sweep: {len(solved)} solves + refinement in {elapsed:.0f} s (manifold included), Q* = "
        f"{res.best.cost:.6f} (best sweep point {res.best_evaluation.cost:.6f}); dense scan best "
        f"{scan['best']['cost']:.6f}"
    )
    assert {e.branch for e in res.evaluations} == set(range(8))  # every component searched
    assert len({e.branch for e in solved}) == 2  # and solved on the two with feasible poses
    assert res.best.success
    assert res.best.cost <= 1.005 * scan["best"]["cost"]


# -- multistart over all of Γ vs the chart ----------------------------------------------------
@pytest.mark.slow
def test_multistart_beats_cma_on_the_local_chart_on_the_panda():
    """From the ready pose the chart holds the best basin; from another pose on Γ it does not."""
    pb = rr.examples.panda_problem(N=20)
    other = pb.replace(theta0=rr.SelfMotionManifold(pb).spread(12)[1])  # same Q* landscape, other chart
    with ThreadPoolExecutor(2) as ex:
        kw = dict(executor=ex, progress=False)
        ms = rr.search_initial_pose(other, "multistart", starts=12, **kw)
        cma_ready = rr.search_initial_pose(pb, "cma", evaluations=24, **kw)
        cma_other = rr.search_initial_pose(other, "cma", evaluations=24, **kw)
    print(
        f"multistart {ms.best.cost:.8f} ({len(ms.evaluations)} solves); chart CMA from the ready pose "
        f"{cma_ready.best.cost:.8f}, from the other pose {cma_other.best.cost:.8f}"
    )
    assert [int(e.alpha[0]) for e in ms.evaluations] == list(range(12))  # α: the start's index
    assert ms.best.success
    assert ms.best.cost <= cma_ready.best.cost * (1 + 1e-6)  # the same minimum, to IPOPT's tolerance
    assert ms.best.cost < 0.95 * cma_other.best.cost


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scan", action="store_true", help="recompute tests/data/panda_pose_scan.json")
    ap.add_argument("--checkpoint", default=None, help="a stage-2 checkpoint to resume the scan from")
    args = ap.parse_args()
    if args.scan:
        out = make_scan(args.checkpoint)
        print(json.dumps({k: out[k] for k in ("best", "seconds", "refined_local_minima")}, indent=1))
