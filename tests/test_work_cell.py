"""A URDF arm against a table: the unconstrained optimum puts the elbow through it, the table and
the link capsules keep every capsule above it — by the verdict and by pinocchio's kinematics of
the URDF (an independent computation of the capsules' lowest points)."""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

import numpy as np
import pytest

import redres as rr
from redres.results.verdict import judge

pin = pytest.importorskip("pinocchio")


def panda_urdf() -> Path:
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    found = [f for f in files if str(f).endswith("panda_description/urdf/panda.urdf")]
    if not found:
        pytest.skip("example-robot-data has no panda.urdf")
    return Path(str(found[0].locate()))


CAPSULES = [
    rr.Capsule("elbow", ("joint3", "joint4"), 0.07),
    rr.Capsule("forearm", ("joint4", "joint5"), 0.065),
]


def lowest_points(path: Path, sol, rate: float = 200.0) -> dict[str, float]:
    """Each capsule's lowest point [m] over the motion sampled at ``rate``, by pinocchio."""
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    ids = {f"joint{k}": model.getJointId(f"panda_joint{k}") for k in range(1, 8)}
    out = dict.fromkeys((c.name for c in CAPSULES), np.inf)
    for q in sol.sample(rate=rate).q:
        full = np.zeros(model.nq)
        full[:7] = q  # the fingers stay at 0
        pin.forwardKinematics(model, data, full)
        for c in CAPSULES:
            low = min(data.oMi[ids[p]].translation[2] for p in c.points) - c.radius
            out[c.name] = min(out[c.name], low)
    return out


@pytest.mark.slow  # two direct solves and a continuation on the 7-dof Panda, ~10-20 s
def test_a_table_keeps_the_link_capsules_above_it():
    path = panda_urdf()
    arm = rr.SerialChain.from_urdf(path, end_effector="panda_hand_tcp")
    base = rr.Problem(
        arm, rr.examples.panda_problem().task, tf=2.0, N=12, capsules=CAPSULES, self_collision=False
    )
    theta0 = rr.start_pose(base, near=rr.examples.PANDA_READY)
    free = rr.solve_direct(base.replace(theta0=theta0))
    assert free.feasible  # no table yet
    low = lowest_points(path, free)  # measured: elbow 0.2146 m, forearm 0.3012 m
    table_z = min(low.values()) + 0.03  # the free motion's elbow goes 3 cm through this table
    table = rr.HalfSpaceObstacle((0.0, 0.0, 1.0), table_z, links=("elbow", "forearm"), name="table")
    pb = base.replace(obstacles=[table], theta0=theta0)
    assert judge(pb, free.theta, free.v)["table"].value == pytest.approx(0.03, abs=1e-3)

    sol = rr.solve_feasible(pb, theta0=rr.start_pose(pb, near=theta0))
    assert sol.feasible and sol.verdict["table"].passed  # measured: 5.0e-4 m, within 1e-3
    fk = lowest_points(path, sol)
    depth = table_z - min(fk.values())
    assert depth <= 1e-3  # measured 5.1e-4 m: the elbow rests on the table
    assert depth == pytest.approx(sol.verdict["table"].value, abs=5e-5)  # the verdict's own number
