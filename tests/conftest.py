"""Shared problem factories: each paper variant is built (and its model compiled) once."""

import os

import numpy as np
import pytest

import redres as rr

# A solve on a cold kernel cache may start a compile in the background; the suite never does
# (the test of that behaviour turns it on): the solves of a test run stay in their process.
os.environ["REDRES_BACKGROUND_COMPILE"] = "0"


@pytest.fixture(scope="session")
def paper_free():
    """The paper's example without inequality constraints (Fig. 1)."""
    return rr.examples.paper_problem(constraints=False)


@pytest.fixture(scope="session")
def paper_con():
    """The paper's example with the inequality constraints (Fig. 2)."""
    return rr.examples.paper_problem(constraints=True)


@pytest.fixture(params=[False, True], ids=["free", "constrained"], scope="session")
def paper(request, paper_free, paper_con):
    """Both paper variants."""
    return paper_con if request.param else paper_free


def fd_jacobian(f, x, eps=1e-6):
    """Central finite-difference Jacobian of a numpy function f: R^n -> R^k, shape (k, n)."""
    x = np.asarray(x, float)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        cols.append((np.atleast_1d(f(x + e)) - np.atleast_1d(f(x - e))) / (2 * eps))
    return np.stack(cols, axis=-1)


@pytest.fixture(scope="session")
def direct_free(paper_free):
    """solve_direct on the unconstrained paper example (solved once per session)."""
    return rr.solve_direct(paper_free)


@pytest.fixture(scope="session")
def direct_con(paper_con):
    """solve_direct on the constrained paper example (solved once per session)."""
    return rr.solve_direct(paper_con)


@pytest.fixture(scope="session")
def direct(request, paper, direct_free, direct_con):
    """solve_direct on both variants, matching the ``paper`` fixture."""
    return direct_con if paper.has_state_penalty else direct_free
