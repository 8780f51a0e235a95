"""The shapes the result types' docstrings give (``shape (N+1, n − m)`` in their Attributes) are
the shapes of the arrays they hold, on a problem where N, n, m and n − m all differ."""

from __future__ import annotations

import inspect
import re

import numpy as np
import pytest

import redres as rr
from redres.drivers.stage2.checkpoint import Evaluation
from redres.model.symbolic import Costates, Gradient, Samples
from redres.model.symbolic import Rollout as Trajectory
from redres.results.trajectory import SampledTrajectory

K = 7  # samples asked for


def documented_shapes(cls) -> dict[str, str]:
    """``{attribute: "N+1, n"}`` from the Attributes section of ``cls``'s docstring."""
    doc = inspect.getdoc(cls) or ""
    section = doc.split("Attributes:", 1)[1] if "Attributes:" in doc else ""
    section = re.split(r"\n\S", section, maxsplit=1)[0]  # up to the next unindented heading
    entries = re.split(r"\n    (?=\w+(?: \(\w+\))?: )", "\n" + section)
    out = {}
    for entry in entries:
        head = re.match(r"\s*(\w+)(?: \(\w+\))?: ", entry)
        shape = re.search(r"shape \(([^)]*)\)", entry)
        if head and shape:
            out[head.group(1)] = shape.group(1)
    return out


def evaluate(shape: str, dims: dict[str, int]) -> tuple[int, ...]:
    """``"N+1, n − m"`` at the problem's numbers."""
    parts = [p.strip() for p in shape.replace("−", "-").split(",") if p.strip()]
    return tuple(int(eval(re.sub(r"(\d)([a-zA-Z])", r"\1*\2", p), {}, dims)) for p in parts)


@pytest.fixture(scope="module")
def case():
    pb = rr.examples.planar_problem(5, N=6)  # N = 6, n = 5, m = 2, n − m = 3
    sol = rr.solve_direct(pb, max_iter=5)
    model = pb.model
    dims = {"N": pb.N, "n": pb.n, "m": pb.m, "K": K}
    times = np.linspace(pb.t0, pb.tf, K)
    traj = model.rollout(pb.theta0, sol.v)
    objects = {
        rr.Solution: sol,
        Trajectory: traj,
        Gradient: model.gradient(pb.theta0, sol.v),
        Costates: model.costates(traj.theta, traj.penalty_state, sol.v),
        Samples: model.sample(sol.theta, sol.v, times, accelerations=True),
        SampledTrajectory: sol.sample(rate=(K - 1) / (pb.tf - pb.t0)),
    }
    return objects, dims


@pytest.mark.parametrize(
    "cls", [rr.Solution, Trajectory, Gradient, Costates, Samples, SampledTrajectory], ids=lambda c: c.__name__
)
def test_documented_shapes_are_the_real_ones(case, cls):
    objects, dims = case
    shapes = documented_shapes(cls)
    assert shapes, f"{cls.__name__} documents no shapes"
    for name, shape in shapes.items():
        value = getattr(objects[cls], name)
        if value is None:  # e.g. a direct solve has no costates
            continue
        assert np.shape(value) == evaluate(shape, dims), f"{cls.__name__}.{name}: documented ({shape})"


def test_an_evaluations_documented_shapes():
    pb = rr.examples.planar_problem(5, N=6)
    res = rr.search_initial_pose(pb, "ep", evaluations=2, refine=False, finish=False, progress=False)
    shapes = documented_shapes(Evaluation)
    dims = {"N": pb.N, "n": pb.n, "m": pb.m}
    for name, shape in shapes.items():
        assert np.shape(getattr(res.evaluations[0], name)) == evaluate(shape, dims), name
