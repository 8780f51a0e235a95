import casadi as ca
import numpy as np
import pytest

import redres as rr


def test_paper_circle_is_eq_36():
    task = rr.Circle(center=(3.0, 0.0), radius=1.0, period=1.0, start_angle=np.pi)
    t = np.linspace(0, 1, 17)
    np.testing.assert_allclose(
        task.position(t), np.c_[3 - np.cos(2 * np.pi * t), -np.sin(2 * np.pi * t)], atol=1e-12
    )
    np.testing.assert_allclose(
        task.velocity(t),
        np.c_[2 * np.pi * np.sin(2 * np.pi * t), -2 * np.pi * np.cos(2 * np.pi * t)],
        atol=1e-12,
    )


def test_clockwise_reverses_the_direction():
    ccw = rr.Circle((0, 0), 2.0, period=2.0)
    cw = rr.Circle((0, 0), 2.0, period=2.0, clockwise=True)
    np.testing.assert_allclose(ccw.velocity(0.0), [0, 2 * np.pi])
    np.testing.assert_allclose(cw.velocity(0.0), [0, -2 * np.pi])


def test_general_task_from_an_expression():
    task = rr.Task(lambda t: ca.vertcat(t**2, ca.sin(t)), name="parabola")
    assert task.dim == 2
    np.testing.assert_allclose(task.velocity(0.5), [1.0, np.cos(0.5)])


def test_task_that_fails_is_reported():
    with pytest.raises(rr.InvalidProblemError, match="task position"):
        rr.Task(lambda t: np.array(t) + "x")


@pytest.mark.parametrize(
    "kw", [dict(radius=0.0), dict(radius=-1.0), dict(period=0.0), dict(center=(1, 2, 3, 4))]
)
def test_bad_circle(kw):
    args = dict(center=(0, 0), radius=1.0) | kw
    with pytest.raises(rr.InvalidProblemError):
        rr.Circle(**args)
