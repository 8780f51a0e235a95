import casadi as ca
import numpy as np
import pytest
from conftest import fd_jacobian
from hypothesis import given, settings
from hypothesis import strategies as st

import redres as rr

lengths = st.lists(st.floats(0.2, 3.0), min_size=2, max_size=7)


@settings(max_examples=25, deadline=None)
@given(lengths=lengths, seed=st.integers(0, 2**31 - 1))
def test_fk_and_jacobian_match_finite_differences(lengths, seed):
    arm = rr.PlanarArm(lengths)
    theta = np.random.default_rng(seed).uniform(-np.pi, np.pi, arm.n)
    J = arm.jacobian(theta)
    assert J.shape == (2, arm.n)
    np.testing.assert_allclose(J, fd_jacobian(arm.forward_kinematics, theta), atol=1e-7)
    # the end effector is at distance <= reach, and equals the sum of link vectors
    phi = np.cumsum(theta)
    expected = np.array([np.sum(arm.link_lengths * np.cos(phi)), np.sum(arm.link_lengths * np.sin(phi))])
    np.testing.assert_allclose(arm.forward_kinematics(theta), expected, atol=1e-12)


def test_named_points_of_the_paper_arm():
    arm = rr.PlanarArm([3.0, 2.5, 2.0])
    theta = np.array([0.3, -0.4, 0.5])
    pts = arm.points(theta)
    assert list(pts) == ["joint1", "joint2", "joint3", "ee"]
    np.testing.assert_allclose(pts["joint1"], [0, 0])
    np.testing.assert_allclose(pts["joint2"], 3.0 * np.array([np.cos(0.3), np.sin(0.3)]))
    np.testing.assert_allclose(arm.point("link2_end", theta), pts["joint3"])
    np.testing.assert_allclose(arm.point("link3_end", theta), pts["ee"])
    # the paper's eq. 38 uses the end of link 2
    x2 = 3 * np.cos(0.3) + 2.5 * np.cos(-0.1)
    y2 = 3 * np.sin(0.3) + 2.5 * np.sin(-0.1)
    np.testing.assert_allclose(pts["joint3"], [x2, y2])
    sym = arm.point("ee", ca.SX.sym("q", 3))
    assert isinstance(sym, ca.SX) and sym.shape == (2, 1)


def test_unknown_point_names_the_choices():
    arm = rr.PlanarArm([1.0, 1.0])
    with pytest.raises(rr.UnknownPointError, match=r"no point 'elbow'.*joint1"):
        arm.point("elbow", np.zeros(2))


@pytest.mark.parametrize("bad", [[1.0], [1.0, -1.0], [1.0, np.nan], [[1.0, 2.0]]])
def test_bad_link_lengths(bad):
    with pytest.raises(rr.InvalidProblemError, match="link"):
        rr.PlanarArm(bad)
