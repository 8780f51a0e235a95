"""Every figure function draws and returns a Figure; the animation saves as a GIF."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import pytest
from matplotlib.figure import Figure

import redres as rr
from redres import plot


@pytest.fixture(scope="module")
def lbfgs(paper_con):
    return rr.solve_indirect(paper_con, "lbfgs")


def test_figures(direct_con, lbfgs, paper_con):
    figs = [
        plot.plot_joint_angles(direct_con),
        plot.plot_joint_rates(direct_con),
        plot.plot_arm(direct_con),
        plot.plot_convergence(lbfgs, reference=direct_con.cost),
        plot.plot_overlay(lbfgs, direct_con),
        plot.plot_solution(direct_con),
    ]
    res = rr.search_initial_pose(paper_con, "grid", budget=8, progress=False, refine=False)
    figs.append(plot.plot_landscape(res))
    for f in figs:
        assert isinstance(f, Figure) and f.axes
        data_axes = [ax for ax in f.axes if ax.has_data()]
        assert any(ax.get_xlabel() for ax in data_axes)  # axes are labelled, with units
        assert all(ax.get_ylabel() for ax in data_axes)
    plt.close("all")


def test_animation_saves_as_gif(direct_con, tmp_path, paper_con):
    short = rr.Solution.from_controls(
        paper_con.replace(N=10), direct_con.u[::10], converged=True, status="", message="", solver="test"
    )
    anim = plot.animate(short, interval=20)
    path = tmp_path / "arm.gif"
    anim.save(path, writer="pillow")
    assert path.stat().st_size > 1000
