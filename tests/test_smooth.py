"""Smooth trajectories out: the cubic hold keeps the accelerations continuous at the nodes, and
acceleration limits are penalized, imposed as hard constraints and checked by the verdict."""

import numpy as np
import pytest

import redres as rr

ARM = rr.PlanarArm([1.0, 0.8, 0.6])
TASK = rr.Circle(center=(1.2, 0.3), radius=0.3, period=1.0)


@pytest.fixture(scope="module")
def start():
    return rr.start_pose(rr.Problem(ARM, TASK, N=20), near=[0.3, 0.5, 0.5])


def _node_jumps(sol, accelerations=True):
    """max |q̈(t_k⁻) − q̈(t_k⁺)| over the inner nodes: the end of interval k−1 against the start of k."""
    pb, f = sol.problem, sol.problem.model.sampler(accelerations=True)
    idx = pb.model.hold.indices()
    out = []
    for k in range(1, pb.N):
        left = f(sol.theta[k - 1], *[sol.v[i[k - 1]] for i in idx], pb.t[k - 1], pb.h)[2]
        right = f(sol.theta[k], *[sol.v[i[k]] for i in idx], pb.t[k], 0.0)[2]
        out.append(float(np.abs(np.array(left) - np.array(right)).max()))
    return max(out)


def test_the_cubic_hold_keeps_the_accelerations_continuous_at_the_nodes(start):
    linear = rr.solve_direct(rr.Problem(ARM, TASK, theta0=start, N=20))
    cubic = rr.solve_direct(rr.Problem(ARM, TASK, theta0=start, N=20, hold="cubic"))
    assert linear.success and cubic.success
    # measured: the first-order hold's accelerations jump by up to 4.7 rad/s² at the nodes
    assert _node_jumps(linear) > 1.0
    assert _node_jumps(cubic) < 1e-6  # measured 1e-14
    # and the rates stay continuous; the sampled trajectory meets its nodes
    traj = cubic.sample(rate=400.0)
    j = np.flatnonzero(np.isclose(traj.t[:, None], cubic.t[None, :], atol=1e-12).any(axis=1))
    assert np.abs(traj.q[j] - cubic.theta[np.round(traj.t[j] / cubic.problem.h).astype(int)]).max() < 1e-12
    assert abs(cubic.cost - linear.cost) / linear.cost < 1e-2


def test_the_cubic_hold_closes_the_cycle_in_accelerations_too(start):
    sol = rr.solve_direct(rr.Problem(ARM, TASK, theta0=start, N=20, hold="cubic"), closure="exact")
    pb, f = sol.problem, sol.problem.model.sampler(accelerations=True)
    idx = pb.model.hold.indices()
    end = [np.array(x).ravel() for x in f(sol.theta[-2], *[sol.v[i[-1]] for i in idx], pb.t[-2], pb.h)]
    begin = [np.array(x).ravel() for x in f(sol.theta[0], *[sol.v[i[0]] for i in idx], pb.t[0], 0.0)]
    assert np.abs(end[0] - begin[0]).max() < 1e-9  # positions
    assert np.abs(end[1] - begin[1]).max() < 1e-9  # rates: v_N = v_0
    assert np.abs(end[2] - begin[2]).max() < 1e-6  # accelerations: the neighbours wrap around


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
def test_an_active_acceleration_limit_is_held_by_hard_constraints(start):
    pb = rr.Problem(ARM, TASK, theta0=start, N=20, hold="cubic", boundary="natural")
    free = rr.solve_direct(pb)
    qdd = free.sample(rate=2000.0).qdd
    j = int(np.abs(qdd).max(axis=0).argmax())
    lim = np.full(3, np.inf)
    lim[j] = 0.95 * np.abs(qdd[:, j]).max()  # measured 12.67 rad/s² on joint 1
    limited = pb.replace(acceleration_limits=(-lim, lim))
    pen = rr.solve_direct(limited)
    check = pen.verdict["acceleration_limits"]
    assert check.unit == "rad/s²" and not check.passed  # the penalty leaves 0.017 rad/s² over
    assert pen.cost_terms["acceleration_limit"] > 0
    hard = rr.solve_direct(limited, constraints="hard")
    assert hard.converged and hard.verdict["acceleration_limits"].passed, hard.verdict
    # an independent check: the trajectory sampled at 5 kHz keeps the limit (to the verdict's tolerance)
    qdd = hard.sample(rate=5000.0).qdd
    assert np.abs(qdd[:, j]).max() <= lim[j] + 1e-3
    assert hard.cost >= free.cost


def test_acceleration_limits_are_validated(start):
    pb = rr.Problem(ARM, TASK, theta0=start, N=10)
    with pytest.raises(rr.InvalidProblemError, match="acceleration_limits"):
        pb.replace(acceleration_limits=([1.0, 1.0], [2.0, 2.0]))
    with pytest.raises(rr.InvalidProblemError, match="unknown hold 'quintic'"):
        pb.replace(hold="quintic")


def test_sample_reports_the_jerk_as_the_rate_of_change_of_the_accelerations():
    """Inside each interval the jerk is dq̈/dt (finite differences of q̈ at 2 kHz, away from the
    nodes, where the first-order hold's jerk jumps); with the cubic hold too."""
    for hold in ("linear", "cubic"):
        pb = rr.examples.paper_problem(N=20, hold=hold)
        traj = rr.solve_direct(pb).sample(rate=2000.0)
        assert traj.qddd is not None and traj.qddd.shape == traj.qdd.shape
        fd = np.gradient(traj.qdd, traj.t, axis=0)
        same = traj.interval == np.roll(traj.interval, 1)
        same &= traj.interval == np.roll(traj.interval, -1)  # both neighbours in the sample's interval
        scale = np.abs(traj.qddd[same]).max()
        assert np.abs(fd[same] - traj.qddd[same]).max() <= 1e-3 * scale, hold
