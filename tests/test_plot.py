"""Every figure function draws and returns a Figure; the animation saves as a GIF."""

import dataclasses

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure

import redres as rr
from redres import plot


@pytest.fixture(scope="module")
def lbfgs(paper_con):
    return rr.solve_indirect(paper_con, "lbfgs")


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
def test_figures(direct_con, lbfgs, paper_con):
    figs = [
        plot.plot_joint_angles(direct_con),
        plot.plot_joint_rates(direct_con),
        plot.plot_arm(direct_con),
        plot.plot_convergence(lbfgs, reference=direct_con.cost),
        plot.plot_overlay(lbfgs, direct_con),
        plot.plot_solution(direct_con),
    ]
    res = rr.search_initial_pose(paper_con, "grid", grid_points=8, progress=False, refine=False)
    figs.append(plot.plot_landscape(res))
    for f in figs:
        assert isinstance(f, Figure) and f.axes
        data_axes = [ax for ax in f.axes if ax.has_data()]
        assert any(ax.get_xlabel() for ax in data_axes)  # axes are labelled, with units
        # (the arm's time colorbar lies under it: labelled along its long axis, x)
        assert all(
            ax.get_ylabel() or (ax.get_label() == "<colorbar>" and ax.get_xlabel()) for ax in data_axes
        )
    plt.close("all")


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
def test_animation_saves_as_gif(direct_con, tmp_path, paper_con):
    short = rr.Solution.from_controls(
        paper_con.replace(N=10), direct_con.v[::10], converged=True, status="", message="", solver="test"
    )
    anim = plot.animate(short, interval=20)
    path = tmp_path / "arm.gif"
    anim.save(path, writer="pillow")
    assert path.stat().st_size > 1000


# -- spatial arms (dim 3): the Panda, joints 1 and 7 without position limits ------------------
@pytest.fixture(scope="module")
def panda():
    """The Panda on its circle (N = 10), joints 1 and 7 continuous, joint 7 without a rate limit."""
    base = rr.examples.panda_problem(N=10)
    lo, hi = (np.array(b, float) for b in base.joint_limits)
    lo[[0, 6]], hi[[0, 6]] = -np.inf, np.inf
    vlo, vhi = (np.array(b, float) for b in base.velocity_limits)
    vlo[6], vhi[6] = -np.inf, np.inf
    sol = rr.solve_direct(base.replace(joint_limits=(lo, hi), velocity_limits=(vlo, vhi)))
    assert sol.converged
    assert sol.violations() == {"joint_limits": 0.0, "sphere@elbow": 0.0, "velocity_limits": 0.0}
    return sol


def _arm_lines(ax):
    return [line for line in ax.lines if line.get_gid() == "arm"]


def _xyz(line) -> np.ndarray:
    return np.array(line.get_data_3d(), dtype=float).T


def test_plot_arm_in_3d_draws_stick_figures_through_the_robots_points(panda):
    pb = panda.problem
    fig = plot.plot_arm(panda, frames=4)
    ax = fig.axes[0]
    assert ax.name == "3d" and ax.get_zlabel() == "z [length units]"
    arms = _arm_lines(ax)
    # snapshots, the task path, the base marker (and the marks of the verdict: the cycle is open)
    assert len(arms) == 4 and len([ln for ln in ax.lines if ln.get_gid() != "fault"]) == 4 + 2
    for line, k in zip(arms, [0, 3, 7, 10], strict=True):  # linspace(0, N, 4) rounded
        xyz = _xyz(line)
        np.testing.assert_array_equal(xyz, np.array(list(pb.robot.points(panda.theta[k]).values())))
        assert xyz.shape == (8, 3)  # joint1 ... joint7, ee
        np.testing.assert_allclose(xyz[-1], pb.task.position(panda.t[k]), atol=1e-3)  # ee on the path
    path = _xyz(ax.lines[0])
    np.testing.assert_allclose(path, pb.task.position(np.linspace(pb.t0, pb.tf, 200)), atol=1e-15)
    # the sphere, as one wireframe with its legend entry, inside the limits
    (sphere,) = pb.obstacles
    assert [c.get_label() for c in ax.collections] == ["obstacle sphere@elbow (on joint4)"]
    assert "obstacle sphere@elbow (on joint4)" in [t.get_text() for t in ax.get_legend().get_texts()]
    lims = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    assert np.all(lims[:, 0] <= sphere.center - sphere.radius)
    assert np.all(lims[:, 1] >= sphere.center + sphere.radius)
    # equal scales: the box's sides are proportional to the axis ranges
    box = np.asarray(ax.get_box_aspect(), float)
    ranges = lims[:, 1] - lims[:, 0]
    np.testing.assert_allclose(box / box[0], ranges / ranges[0], rtol=1e-12)
    plt.close(fig)


def test_plot_arm_in_3d_draws_segment_obstacles_as_balls(panda):
    seg = rr.SegmentObstacle(center=(0.3, 0.3, 0.2), radius=0.05, points=("joint4", "joint5"), name="post")
    sol = dataclasses.replace(panda, problem=panda.problem.replace(obstacles=(seg,)))
    ax = plot.plot_arm(sol, frames=3).axes[0]
    assert [c.get_label() for c in ax.collections] == ["obstacle post (on joint4-joint5)"]
    lims = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
    assert np.all(lims[:, 1] >= np.array(seg.center) + seg.radius)  # the ball is inside the box
    plt.close("all")


def test_plot_arm_refuses_axes_of_the_wrong_dimension(panda, direct_con):
    with pytest.raises(rr.InvalidOptionError, match="dim 3 needs 3-D axes"):
        plot.plot_arm(panda, ax=plt.figure().add_subplot())
    with pytest.raises(rr.InvalidOptionError, match="dim 2 needs 2-D axes"):
        plot.plot_arm(direct_con, ax=plt.figure().add_subplot(projection="3d"))
    plt.close("all")


def test_plot_solution_in_3d_puts_the_joint_plots_beside_the_arm(panda):
    pb = panda.problem
    fig = plot.plot_solution(panda)
    arm = [ax for ax in fig.axes if ax.name == "3d"]
    assert len(arm) == 1 and len(_arm_lines(arm[0])) == 12
    angles = [ax for ax in fig.axes if ax.get_ylabel().startswith("joint") and "[rad]" in ax.get_ylabel()]
    assert [ax.get_ylabel() for ax in angles] == [f"{k} [rad]" for k in pb.robot.joint_names]
    for i, ax in enumerate(angles):
        np.testing.assert_array_equal(ax.lines[0].get_ydata(), panda.theta[:, i])
    (rates,) = [ax for ax in fig.axes if ax.get_ylabel() == "joint rate [rad/s]"]
    assert len(rates.get_lines()) == 7 + 2 * 2  # one step line per joint, ±2.175 and ±2.61 rad/s
    # joints 1 and 7 have no position limit: no band, and finite axis limits around the data
    lo, hi = pb.joint_limits
    open_cycle = np.abs(panda.theta[-1] - panda.theta[0]) > 1e-3  # the joints whose cycle is open
    assert open_cycle.any() and "periodicity" in [c.name for c in panda.verdict.failed]
    for i in range(7):
        ax, free = angles[i], i in (0, 6)
        assert len(ax.collections) == (0 if free else 2)  # two shaded bands per limited joint
        curves = [ln for ln in ax.lines if ln.get_gid() != "over limit"]
        assert len(curves) == (1 if free else 3)  # the curve, and the two limit lines
        # the open cycle marked at t_f on those joints (and nothing else: within the limits)
        marked = [ln for ln in ax.lines if ln.get_gid() == "over limit"]
        assert bool(marked) == open_cycle[i]
        for ln in marked:
            x = np.asarray(ln.get_xdata(), float)[np.isfinite(np.asarray(ln.get_ydata(), float))]
            np.testing.assert_allclose(x, pb.tf)
        expect = (
            (panda.theta[:, i].min() - 0.3, panda.theta[:, i].max() + 0.3)
            if free
            else (lo[i] - 0.3, hi[i] + 0.3)
        )
        np.testing.assert_allclose(ax.get_ylim(), expect, rtol=1e-12)
    fig.canvas.draw()  # renders: no infinite or NaN limit anywhere
    plt.close(fig)


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
def test_animation_in_3d_saves_a_gif_with_one_frame_per_node(panda, tmp_path):
    from PIL import Image

    anim = plot.animate(panda, interval=20)
    path = tmp_path / "panda.gif"
    anim.save(path, writer="pillow")
    with Image.open(path) as gif:
        assert gif.n_frames == panda.t.size == 11
        first = np.asarray(gif.convert("RGB"), dtype=int)
        gif.seek(gif.n_frames - 1)
        last = np.asarray(gif.convert("RGB"), dtype=int)
    assert first.shape == last.shape and np.abs(first - last).sum() > 0  # the arm moves


def test_joint_rates_are_drawn_continuous_through_the_node_rates(direct_con):
    """Eight samples per interval of the integrated model; at the nodes, Solution.theta_dot."""
    fig = plot.plot_joint_rates(direct_con)
    line = fig.axes[0].get_lines()[0]
    t, qd = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    assert t.size == 8 * direct_con.problem.N + 1
    at_nodes = np.isin(np.round(t, 9), np.round(direct_con.t, 9))
    np.testing.assert_allclose(qd[at_nodes], direct_con.theta_dot[:, 0], atol=1e-9)
    plt.close(fig)
