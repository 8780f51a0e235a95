"""The default boundary's staged solve (redres.solvers.cycle): the cycle closes in positions first,
then in rates, then within the verdict's tolerances (issue 27, item 4)."""

import numpy as np
import pytest

import redres as rr
from redres.solvers.cycle import cycle_open

# measured on a planar 4R with long links (7.5/4 each), no limits, from this start pose: the plain
# solve converges with the cycle open by 2.56e-3 rad (rates 1.92e-3 rad/s), Q* 6.3038550338; the
# staged solve closes it (2.5e-4, 2.3e-4) at Q* 6.3081475688, +0.07 %, with K_f, K_r x10
PLAIN, STAGED = 6.3038550338, 6.3081475688


@pytest.fixture(scope="module")
def arm4():
    pb = rr.examples.planar_problem(4, boundary="periodic", joint_limits=None, velocity_limits=None)
    return pb, pb.start_pose([0.1091, 2.6579, -0.4521, 0.0731])


@pytest.fixture(scope="module")
def staged(arm4):
    pb, q0 = arm4
    return rr.solve_direct(pb, theta0=q0)


def test_the_plain_solve_converges_to_an_open_cycle(arm4):
    pb, q0 = arm4
    plain = rr.solve_direct(pb, theta0=q0, phases="one")
    assert plain.converged and cycle_open(plain)
    assert plain.cost == pytest.approx(PLAIN, rel=1e-8)
    assert plain.verdict["periodicity"].value == pytest.approx(2.558e-3, rel=1e-2)
    assert "phases" not in plain.extras


def test_the_default_solve_closes_the_cycle(staged):
    assert staged.converged and not cycle_open(staged)
    assert staged.cost == pytest.approx(STAGED, rel=1e-8)
    assert staged.cost <= 1.001 * PLAIN  # the price of closing it: 0.07 %
    phases = staged.extras["phases"]
    assert [r["phase"] for r in phases] == ["positions", "cycle", "polish"]
    assert [r["cycle_scales"] for r in phases] == [[1.0, 0.0], [1.0, 1.0], [10.0, 10.0]]
    assert phases[1]["cost"] == pytest.approx(PLAIN, rel=1e-8)  # phase 2 finds the plain optimum
    assert staged.extras["cycle_scales"] == [10.0, 10.0]
    assert staged.iterations == sum(r["iterations"] for r in phases)
    assert staged.solve_time == pytest.approx(sum(r["solve_time"] for r in phases))
    assert "staged solve: the cycle closed in positions first" in staged.message


def test_an_initial_guess_skips_phase_one(arm4, staged):
    pb, q0 = arm4
    again = rr.solve_direct(pb, theta0=q0, initial_guess=staged)
    assert [r["phase"] for r in again.extras["phases"]] == ["cycle", "polish"]
    assert again.cost == pytest.approx(STAGED, rel=1e-7) and not cycle_open(again)


def test_the_phases_share_one_nlp_whose_parameters_scale_the_cycle(arm4):
    pb, _ = arm4
    nlp = rr.build_direct(pb)
    assert nlp.cycle_scales and nlp.parameters(1, 0).tolist() == [1.0, 0.0]
    assert nlp is rr.build_direct(pb)  # built once, every phase solves it
    paper = rr.build_direct(rr.examples.paper_problem(True))  # periodic positions: no parameters
    assert not paper.cycle_scales and paper.parameters().size == 0
    with pytest.raises(rr.InvalidOptionError, match="scales the cycle"):
        paper.parameters(1, 0)
    with pytest.raises(rr.InvalidOptionError, match="phases"):
        rr.solve_direct(pb, phases="two")


def test_the_paper_preset_is_solved_once(paper_con):
    sol = rr.solve_direct(paper_con)
    assert "phases" not in sol.extras
    assert sol.cost == pytest.approx(2.2855713304, rel=1e-9)


def test_the_scaled_gradient_is_the_gradient_of_the_scaled_cost(arm4):
    pb, q0 = arm4
    rng = np.random.default_rng(3)
    V = rng.normal(0, 0.3, (pb.N + 1, 2))
    scales = (3.0, 0.5)
    gr = pb.model.gradient(q0, V, scales)
    assert gr.value == pytest.approx(pb.model.cost(q0, V, scales).value, rel=1e-12)
    d = rng.normal(size=V.shape)
    eps = 1e-6
    fd = (pb.model.cost(q0, V + eps * d, scales).value - pb.model.cost(q0, V - eps * d, scales).value) / (
        2 * eps
    )
    assert float(np.sum(gr.controls * d)) == pytest.approx(fd, rel=1e-6)
    base = pb.model.cost(q0, V)
    scaled = pb.model.cost(q0, V, scales)
    assert scaled.terms["periodic"] == pytest.approx(3.0 * base.terms["periodic"])
    assert scaled.terms["periodic_rate"] == pytest.approx(0.5 * base.terms["periodic_rate"])


@pytest.mark.slow  # about 20 s: L-BFGS runs 1050 iterations over the three phases
def test_the_indirect_default_closes_the_cycle_at_the_direct_cost(arm4):
    pb, q0 = arm4
    sol = rr.solve_indirect(pb, "lbfgs", theta0=q0)
    assert sol.converged and not cycle_open(sol)
    assert sol.cost == pytest.approx(STAGED, rel=1e-8)
    assert [r["phase"] for r in sol.extras["phases"]] == ["positions", "cycle", "polish"]
    assert sol.iterations == sum(r["iterations"] for r in sol.extras["phases"])
