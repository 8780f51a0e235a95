"""The figures show the verdict: the arm red where (and when) a check fails, the offending joint,
link or point marked, the over-limit stretches on the joint and rate panels, the verdict in the
titles, legends off the data; the stage-2 landscape draws each evaluation as what it is.

The failures are computed here by hand (joint limits, the obstacle's distance, the rate limits at
the model's samples), not taken from the verdict, and the drawn artists are checked against them.
"""

import dataclasses
import gc
import types

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgba

import redres as rr
from redres import Evaluation, plot
from redres.reports import marks

RED = to_rgba("tab:red")
TOL = 1e-3
#: A start pose on the paper's self-motion manifold from which the motion can be made feasible
#: (stage 2's answer to the paper's example at N = 50).
FEASIBLE_THETA0 = (1.3053800093027972, -1.789195054750496, -1.6105800569454969)


@pytest.fixture(scope="module")
def feasible():
    sol = rr.solve_feasible(rr.examples.paper_problem(theta0=FEASIBLE_THETA0))
    assert sol.feasible
    return sol


@pytest.fixture(scope="module")
def rate_only():
    """From the feasible start, the penalized optimum: only a rate limit fails, near t₀."""
    sol = rr.solve_direct(rr.examples.paper_problem(theta0=FEASIBLE_THETA0))
    assert [c.name for c in sol.verdict.failed] == ["velocity_limits"]
    return sol


def _by_hand(sol):
    """The failures at the verdict's instants, by hand: {name: (K,) bool} for the joint limits of
    each joint side, r7 (link2_end within √2 − tol of its center), each rate side; and the poses."""
    pb = sol.problem
    S = pb.samples_per_interval  # the verdict's instants: S per interval from its node, and t_f
    t = np.concatenate([(pb.t[:-1, None] + np.arange(S) * (pb.h / S)).ravel(), pb.t[-1:]])
    smp = pb.model.sample(sol.theta, sol.v, t)
    lo, hi = pb.joint_limits
    vlo, vhi = pb.velocity_limits
    (r7,) = pb.obstacles
    p = np.array([pb.robot.point("link2_end", q) for q in smp.theta])
    out = {"r7": r7.radius - np.linalg.norm(p - np.asarray(r7.center), axis=1) > TOL}
    for i, name in enumerate(pb.robot.joint_names):
        out[f"{name} upper"] = smp.theta[:, i] - hi[i] > TOL
        out[f"{name} lower"] = lo[i] - smp.theta[:, i] > TOL
        out[f"{name} rate upper"] = smp.rate[:, i] - vhi[i] > TOL
        out[f"{name} rate lower"] = vlo[i] - smp.rate[:, i] > TOL
    return t, smp, out


def _poses(pb, smp) -> np.ndarray:
    """The arm's points (joint1 ... ee) at every sample, shape (K, points, dim)."""
    return np.array([list(pb.robot.points(q).values()) for q in smp.theta], dtype=float)


def _instants(poses, drawn) -> np.ndarray:
    """The samples whose pose is the drawn stick figure (points, dim)."""
    return np.flatnonzero(np.all(np.abs(poses - drawn[None]) < 1e-9, axis=(1, 2)))


def _red(line) -> bool:
    return to_rgba(line.get_color()) == RED


def _xy(line) -> np.ndarray:
    return np.column_stack([np.asarray(d, float) for d in line.get_data()])


def _no_overlap(fig, *axes) -> None:
    """Each of the axes' legends lies outside those axes (so it covers none of their data) and
    inside the figure (the figure drawn once)."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    for ax in axes:
        box, frame = ax.get_legend().get_window_extent(r), ax.get_window_extent(r)
        assert box.x0 >= frame.x1 or box.x1 <= frame.x0 or box.y0 >= frame.y1 or box.y1 <= frame.y0
        assert box.x0 >= fig.bbox.x0 - 1 and box.x1 <= fig.bbox.x1 + 1
        assert box.y0 >= fig.bbox.y0 - 1 and box.y1 <= fig.bbox.y1 + 1


# -- the marks: the verdict's rows at its instants ---------------------------------------------
def test_the_marks_are_the_verdicts_failures_where_and_when_they_happen(direct_con):
    v = direct_con.verdict
    assert [c.name for c in v.failed] == ["joint_limits", "r7", "velocity_limits"]
    mk = marks.marks_of(direct_con)
    assert mk.headline() == "infeasible: joint_limits, r7, velocity_limits"
    t, _, hand = _by_hand(direct_con)
    np.testing.assert_allclose(mk.t, t, atol=1e-12)
    by_name = {"r7" if f.check == "r7" else f.what: f for f in mk.faults}
    assert set(by_name) == {k for k, over in hand.items() if over.any()}
    for name, f in by_name.items():
        np.testing.assert_array_equal(f.over, hand[name])  # beyond exactly where, by hand
    assert by_name["joint1 lower"].points == ("joint1",)
    assert by_name["joint1 lower"].links == (("joint1", "joint2"),)  # the link joint 1 moves
    assert by_name["r7"].points == ("link2_end",) and by_name["r7"].what == "point link2_end"
    for c in v.failed:  # the verdict's first and worst instants are inside the marked stretches
        rows = [f for f in mk.faults if f.check == c.name]
        assert c.detail in [f.what for f in rows]
        spans = mk.spans(np.any([f.over for f in rows], axis=0))
        for when in (c.time, c.worst_time):
            assert any(a <= when <= b for a, b in spans)


def test_the_marks_of_a_feasible_motion_are_none(feasible):
    mk = marks.marks_of(feasible)
    assert mk.faults == () and mk.headline() == "feasible" and mk.instants() == []


def test_a_solution_of_poses_only_has_no_marks_and_says_so(direct_con):
    pb = direct_con.problem
    zeros = np.zeros((pb.N + 1, 0))
    poses = dataclasses.replace(direct_con, v=zeros, u=zeros)
    assert marks.marks_of(poses) is None
    ax = plot.plot_arm(poses, frames=3).axes[0]
    assert ax.get_title().endswith("verdict not measured (poses only)")
    assert not [ln for ln in ax.lines if ln.get_gid() in ("fault", "arm at fault")]
    plt.close("all")


# -- the arm ----------------------------------------------------------------------------------
def test_plot_arm_draws_the_arm_red_where_the_verdict_fails_and_nowhere_else(direct_con):
    sol, pb = direct_con, direct_con.problem
    t, smp, hand = _by_hand(sol)
    failing = np.any(list(hand.values()), axis=0)  # (K,) some check fails there
    fig = plot.plot_arm(sol, frames=12)
    ax = fig.axes[0]
    assert ax.get_title().endswith("\ninfeasible: joint_limits, r7, velocity_limits")
    # the regular snapshots: red exactly at the nodes where a check fails
    idx = np.linspace(0, pb.N, 12).round().astype(int)
    arms = [ln for ln in ax.lines if ln.get_gid() == "arm"]
    assert len(arms) == 12
    node_sample = [int(np.argmin(np.abs(t - sol.t[k]))) for k in idx]
    assert [_red(ln) for ln in arms] == [bool(failing[s]) for s in node_sample]
    assert any(_red(ln) for ln in arms) and not all(_red(ln) for ln in arms)
    # each failed check at its worst instant: a red snapshot there (regular, or dashed between them)
    extra = [ln for ln in ax.lines if ln.get_gid() == "arm at fault"]
    assert extra and all(_red(ln) and ln.get_linestyle() == "--" for ln in extra)
    drawn = [_xy(ln) for ln in arms if _red(ln)] + [_xy(ln) for ln in extra]
    for c in sol.verdict.failed:
        k = int(np.argmin(np.abs(t - c.worst_time)))
        pose = np.array(list(pb.robot.points(smp.theta[k]).values()))
        assert any(d.shape == pose.shape and np.allclose(d, pose, atol=1e-9) for d in drawn), c.name
    poses = _poses(pb, smp)
    for d in [_xy(ln) for ln in extra]:  # and no dashed arm where nothing fails
        k = _instants(poses, d)
        assert k.size and failing[k].all()
    # the offending point: link2_end inside r7 at r7's worst instant, marked by a cross
    (r7,) = pb.obstacles
    k7 = int(np.argmin(np.abs(t - sol.verdict["r7"].worst_time)))
    at7 = np.asarray(pb.robot.point("link2_end", smp.theta[k7]), float)
    assert np.linalg.norm(at7 - np.asarray(r7.center)) < r7.radius - TOL
    crosses = [ln for ln in ax.lines if ln.get_gid() == "fault" and ln.get_marker() == "X"]
    assert crosses and all(to_rgba(ln.get_markeredgecolor()) == RED for ln in crosses)
    assert any(np.allclose(_xy(ln), at7[None, :], atol=1e-9) for ln in crosses)
    # each marked link2_end is inside the obstacle at its instant (nothing marked where it is clear)
    for ln in crosses:
        for p in _xy(ln):
            assert np.linalg.norm(p - np.asarray(r7.center)) < r7.radius - TOL
    # joint 1's limit and rates: a ring and squares at the base, joint 1's link drawn along
    rings = [ln for ln in ax.lines if ln.get_gid() == "fault" and ln.get_marker() in ("o", "s")]
    assert rings and any(np.allclose(_xy(ln)[0], [0.0, 0.0]) for ln in rings)
    links = [ln for ln in ax.lines if ln.get_gid() == "fault" and ln.get_marker() in ("None", "", None)]
    assert links
    for ln in links:  # each along a link (two consecutive points) of a red arm, nowhere else
        seg = _xy(ln)
        assert any(np.allclose(seg, d[j : j + 2], atol=1e-9) for d in drawn for j in range(len(d) - 1)), seg
    # the legend names each failed row with its worst instant, and covers no data
    texts = [tx.get_text() for tx in ax.get_legend().get_texts()]
    assert "arm where a check fails" in texts
    assert f"r7: point link2_end (worst: t = {sol.verdict['r7'].worst_time:.3g} s)" in texts
    assert any(tx.startswith("joint_limits: joint1 lower") for tx in texts)
    assert any(tx.startswith("velocity_limits: joint1 rate lower") for tx in texts)
    _no_overlap(fig, ax)
    plt.close(fig)


def test_plot_arm_of_a_feasible_motion_marks_nothing_and_says_feasible(feasible):
    fig = plot.plot_arm(feasible)
    ax = fig.axes[0]
    assert ax.get_title().endswith("\nfeasible")
    assert not any(_red(ln) for ln in ax.lines)
    assert not [ln for ln in ax.lines if ln.get_gid() in ("fault", "arm at fault")]
    assert "arm where a check fails" not in [tx.get_text() for tx in ax.get_legend().get_texts()]
    _no_overlap(fig, ax)
    plt.close(fig)


def test_plot_arm_in_3d_marks_the_point_inside_the_sphere():
    """The Panda's sphere moved onto the elbow's path: the elbow (joint4) marked where it is inside."""
    pb = rr.examples.panda_problem(N=10)
    v = np.zeros((pb.N + 1, pb.n - pb.m))  # the pseudoinverse motion: integrated, not solved
    free = rr.Solution.from_controls(pb, v, converged=True, status="", message="", solver="test")
    (sphere,) = pb.obstacles
    elbow = np.array([pb.robot.point("joint4", q) for q in free.theta])
    moved = dataclasses.replace(sphere, center=tuple(elbow[3] + [0.0, 0.0, 0.02]), radius=0.05)
    sol = dataclasses.replace(free, problem=pb.replace(obstacles=(moved,)))
    check = sol.verdict[moved.name]
    assert not check.passed and check.detail == "point joint4"
    fig = plot.plot_arm(sol, frames=11)
    ax = fig.axes[0]
    assert ax.get_title().endswith(f"\ninfeasible: {', '.join(c.name for c in sol.verdict.failed)}")
    crosses = [ln for ln in ax.lines if ln.get_gid() == "fault" and ln.get_marker() == "X"]
    assert crosses
    for ln in crosses:
        for p in np.array(ln.get_data_3d(), float).T:
            assert np.linalg.norm(p - np.asarray(moved.center)) < moved.radius - TOL
    k = 3  # the elbow at node 3 is 0.02 from the center: drawn red, marked there
    arm = [ln for ln in ax.lines if ln.get_gid() == "arm"][k]
    assert _red(arm)
    assert any(
        np.allclose(np.array(ln.get_data_3d(), float).T, elbow[k][None, :], atol=1e-9) for ln in crosses
    )
    plt.close(fig)


# -- the joint and rate panels -----------------------------------------------------------------
def _spans(ax):
    out = []
    for p in ax.patches:
        if p.get_gid() == "fault span":
            x = p.get_x()
            out.append((x, x + p.get_width()))
    return out


def _limit_levels(ax):
    return sorted({float(ln.get_ydata()[0]) for ln in ax.lines if ln.get_linestyle() == "--" and _red(ln)})


def test_joint_angles_mark_the_over_limit_stretch_and_only_it(direct_con):
    sol, pb = direct_con, direct_con.problem
    t, smp, hand = _by_hand(sol)
    fig = plot.plot_joint_angles(sol)
    axs = fig.axes
    assert axs[0].get_title().splitlines()[1].startswith("joint_limits FAILED: joint1 lower by 0.0059 rad")
    lo, hi = pb.joint_limits
    check = sol.verdict["joint_limits"]
    for i, ax in enumerate(axs):
        assert _limit_levels(ax) == [lo[i], hi[i]]  # the limit lines
        over = [ln for ln in ax.lines if ln.get_gid() == "over limit"]
        spans = _spans(ax)
        beyond = hand[f"joint{i + 1} lower"] | hand[f"joint{i + 1} upper"]
        if not beyond.any():
            assert not over and not spans
            continue
        assert i == 0
        (line,) = over
        y = np.asarray(line.get_ydata(), float)
        np.testing.assert_array_equal(np.isfinite(y), beyond)  # red where beyond, by hand
        np.testing.assert_allclose(y[beyond], smp.theta[beyond, 0], atol=1e-12)
        assert (y[beyond] < lo[0] - TOL).all()
        for when in (check.time, check.worst_time):
            assert any(a <= when <= b for a, b in spans)
        inside = np.any([(t >= a) & (t <= b) for a, b in spans], axis=0)
        assert not (inside & ~beyond).any()  # the spans end where the stretch does
        assert ax.get_ylim()[0] < smp.theta[:, 0].min()  # the stretch is inside the axes
    plt.close(fig)


def test_joint_rates_mark_the_over_limit_stretches_and_the_legend_is_off_the_data(direct_con):
    sol = direct_con
    t, _, hand = _by_hand(sol)
    fig = plot.plot_joint_rates(sol)
    (ax,) = [a for a in fig.axes if a.get_ylabel() == "joint rate [rad/s]"]
    assert _limit_levels(ax) == [-2.0, 2.0]
    over = [ln for ln in ax.lines if ln.get_gid() == "over limit"]
    rows = {k: v for k, v in hand.items() if "rate" in k and v.any()}
    assert set(rows) == {"joint1 rate lower", "joint3 rate upper"} and len(over) == len(rows)
    for line, beyond in zip(over, rows.values(), strict=True):  # in the verdict's row order
        y = np.asarray(line.get_ydata(), float)
        np.testing.assert_array_equal(np.isfinite(y), beyond)
        assert (np.abs(y[beyond]) > 2.0 + TOL).all()
    check = sol.verdict["velocity_limits"]
    spans = _spans(ax)
    for when in (check.time, check.worst_time):
        assert any(a <= when <= b for a, b in spans)
    every = np.any(list(rows.values()), axis=0)
    for a, b in spans:  # each span is a stretch of failing instants
        assert every[(t >= a) & (t <= b)].all()
    assert "velocity_limits FAILED: joint1 rate lower" in ax.get_title()
    _no_overlap(fig, ax)
    plt.close(fig)


def test_a_rate_that_fails_round_the_seam_only_is_marked_there_only(rate_only):
    sol = rate_only
    t, _, hand = _by_hand(sol)
    beyond = hand["joint1 rate lower"]
    seam = (t < 0.1) | (t > 0.9)  # joint 1's rate is beyond -2 rad/s round t₀ = t_f only
    assert beyond.any() and not beyond[~seam].any() and sum(v.any() for v in hand.values()) == 1
    fig = plot.plot_solution(sol)
    (rates,) = [a for a in fig.axes if a.get_ylabel() == "joint rate [rad/s]"]
    spans = _spans(rates)
    assert spans and all(b <= 0.1 or a >= 0.9 for a, b in spans)
    for a, b in spans:
        assert beyond[(t >= a) & (t <= b)].all()
    angles = [a for a in fig.axes if a.get_ylabel().startswith("joint") and "[rad]" in a.get_ylabel()]
    assert angles and not any(_spans(a) for a in angles)
    assert angles[0].get_title().endswith("joint_limits held")
    arm = fig.axes[0]
    assert arm.get_title().endswith("\ninfeasible: velocity_limits")
    red = [ln for ln in arm.lines if ln.get_gid() in ("arm", "arm at fault") and _red(ln)]
    pb = sol.problem
    smp = pb.model.sample(sol.theta, sol.v, t)
    assert red
    poses = _poses(pb, smp)
    for ln in red:  # every red arm is at an instant where the rate fails
        hits = _instants(poses, _xy(ln))
        assert hits.size and beyond[hits].all()
    with_legends = [ax for ax in fig.axes if ax.get_legend() is not None]
    assert len(with_legends) == 2  # the arm's and the rates'
    _no_overlap(fig, *with_legends)
    plt.close(fig)


def test_overlay_draws_the_limits_and_both_verdicts(direct_con, feasible):
    fig = plot.plot_overlay(direct_con, direct_con, labels=["a", "b"])
    lo, hi = direct_con.problem.joint_limits
    for i in range(3):
        assert _limit_levels(fig.axes[i]) == [lo[i], hi[i]]
    assert fig.axes[0].get_title() == (
        "a: infeasible: joint_limits, r7, velocity_limits\nb: infeasible: joint_limits, r7, velocity_limits"
    )
    assert [ln.get_gid() for ln in fig.axes[0].lines].count("over limit") == 2  # joint 1, both
    _no_overlap(fig, fig.axes[0])
    plt.close(fig)


@pytest.mark.filterwarnings("ignore:Animation was deleted without rendering")
def test_the_animation_draws_the_arm_red_at_the_failing_nodes(direct_con):
    sol = direct_con
    t, _, hand = _by_hand(sol)
    failing = np.any(list(hand.values()), axis=0)
    anim = plot.animate(sol)
    seen = set()
    for k in range(0, sol.t.size, 4):
        arm, _, label, spots = anim._func(k)  # the frame function, as a save would call it
        s = int(np.argmin(np.abs(t - sol.t[k])))
        assert _red(arm) == bool(failing[s]), k
        assert bool(np.asarray(spots.get_xdata()).size) == bool(failing[s])
        assert ("r7" in label.get_text()) == bool(hand["r7"][s])
        seen.add((bool(failing[s]), bool(hand["r7"][s])))
    assert {(False, False), (True, False), (True, True)} <= seen  # clear, a limit, the obstacle
    del anim  # never saved: matplotlib warns as it goes
    gc.collect()
    plt.close("all")


# -- the landscape ----------------------------------------------------------------------------
def _evaluation(alpha, branch, cost, converged, status, start_feasible, feasible):
    return Evaluation((alpha,), branch, (0.0, 0.0, 0.0), cost, converged, status, start_feasible,
                      feasible=feasible)  # fmt: skip


def _landscape_lines(ax):
    out = {}
    for ln in ax.lines:
        gid = ln.get_gid() or ""
        if gid.startswith("landscape "):
            out.setdefault(gid[len("landscape ") :], []).extend(np.asarray(ln.get_xdata(), float).tolist())
    return {k: sorted(v) for k, v in out.items()}


def test_the_landscape_draws_each_evaluation_as_what_it_is(feasible):
    inf = float("inf")
    ev = [
        _evaluation(-2.0, -1, 2.1, True, "converged", True, True),  # a feasible motion
        _evaluation(-1.5, -1, 3.4, True, "converged", True, False),  # a start within limits, a motion not
        _evaluation(-1.0, -1, 5.0, False, "max_iter", True, None),  # not converged
        _evaluation(-0.5, -1, 4.0, True, "converged", True, None),  # converged, not judged
        _evaluation(0.0, -1, inf, False, "unreachable", False, None),
        _evaluation(0.5, -1, inf, False, "infeasible start", False, None),
        _evaluation(0.5, 1, inf, False, "infeasible start", False, None),
        _evaluation(1.0, 1, inf, False, "error: RuntimeError: boom", True, None),
        _evaluation(1.5, 1, 3.0, True, "converged", True, False),
    ]
    result = types.SimpleNamespace(
        evaluations=ev, alpha=np.array([-2.0]), best=feasible, best_origin="hard", method="grid"
    )
    cls = plot.landscape_classes(ev)
    assert sum(cls.values()).tolist() == [1] * len(ev)  # every evaluation in exactly one class
    fig = plot.plot_landscape(result)
    ax = fig.axes[0]
    drawn = _landscape_lines(ax)
    assert drawn == {
        "feasible": [-2.0],
        "infeasible": [-1.5, 1.5],
        "unconverged": [-1.0],
        "unjudged": [-0.5],
        "unreachable": [0.0],
        "infeasible_start": [0.5, 0.5],  # one on each branch's row
        "failed": [1.0],
        "best": [-2.0],
    }
    # the rug: a row per branch, in the branch's color, only where those starts were
    rows = {}
    for ln in ax.lines:
        if ln.get_gid() == "landscape infeasible_start" and len(ln.get_xdata()):
            rows[float(ln.get_ydata()[0])] = to_rgba(ln.get_color())
    assert len(rows) == 2 and len(set(rows.values())) == 2
    (best,) = [ln for ln in ax.lines if ln.get_gid() == "landscape best"]
    assert to_rgba(best.get_markerfacecolor()) == to_rgba("gold")
    assert (best.get_xdata()[0], best.get_ydata()[0]) == (-2.0, feasible.cost)
    (green,) = [ln for ln in ax.lines if ln.get_gid() == "landscape feasible" and len(ln.get_xdata())]
    assert to_rgba(green.get_color()) == to_rgba("tab:green")
    texts = [tx.get_text() for tx in ax.get_legend().get_texts()]
    assert "solved: motion feasible (verdict holds)" in texts
    assert "solved: motion infeasible (verdict fails)" in texts
    assert f"best: feasible, Q* = {feasible.cost:.4g} (made feasible by hard constraints)" in texts
    assert not any("start pose violates a constraint" in tx for tx in texts)  # the old, wrong label
    assert ax.get_title().endswith("\nbest: feasible")
    # the rug lies under the data
    lo = (ax.transScale + ax.transLimits).transform((0.0, min(e.cost for e in ev)))[1]
    assert lo > max(rows)
    _no_overlap(fig, ax)
    plt.close(fig)


def test_the_landscape_judges_each_motion_by_its_whole_verdict(direct_free, feasible):
    """Without penalties an evaluation's own ``feasible`` judges no limit at all: the landscape
    judges each motion as the answer is judged, by every check."""
    ev = [
        Evaluation(
            (-1.0,), 1, tuple(s.theta[0]), s.cost, True, "converged", True, v=s.v.tolist(), feasible=True
        )
        for s in (direct_free, feasible)
    ]
    result = types.SimpleNamespace(
        evaluations=ev,
        alpha=np.array([-1.0]),
        best=feasible,
        best_origin="evaluation",
        method="grid",
        manifold=types.SimpleNamespace(problem=direct_free.problem),  # the unconstrained example
    )
    ev[1] = dataclasses.replace(ev[1], alpha=(1.0,))
    assert direct_free.verdict.failed and feasible.feasible
    assert plot.landscape_verdicts(result) == [False, True]
    drawn = _landscape_lines(plot.plot_landscape(result).axes[0])
    assert drawn["infeasible"] == [-1.0] and drawn["feasible"] == [1.0]
    plt.close("all")


@pytest.mark.slow  # a stage-2 grid search and its finish
def test_the_landscape_of_the_papers_search_shows_its_feasible_best():
    pb = rr.examples.paper_problem(N=50)
    res = rr.search_initial_pose(pb, "grid", grid_points=12, rng=0, progress=False)
    assert res.best.feasible
    ax = plot.plot_landscape(res).axes[0]
    drawn = _landscape_lines(ax)
    ev = res.evaluations
    for name, mask in plot.landscape_classes(ev, plot.landscape_verdicts(res)).items():
        assert drawn.get(name, []) == sorted(e.alpha[0] for e, m in zip(ev, mask, strict=True) if m)
    # the skipped starts are those whose status says so, each on its own branch's row
    assert drawn["infeasible_start"] == sorted(e.alpha[0] for e in ev if e.status == "infeasible start")
    # every solved evaluation is drawn on its curve as a motion, not as a start that violates
    solved = sorted(e.alpha[0] for e in ev if np.isfinite(e.cost))
    assert sorted(drawn.get("feasible", []) + drawn.get("infeasible", [])) == solved
    (best,) = [ln for ln in ax.lines if ln.get_gid() == "landscape best"]
    assert to_rgba(best.get_markerfacecolor()) == to_rgba("gold")
    assert ax.get_title().endswith("\nbest: feasible")
    plt.close("all")
