"""The stage-2 search methods, registered by name.

A method is one module that defines how it walks the self-motion manifold and registers itself
with one line, :func:`register_method` (as mink adds a limit):

========================  ===============================================================
``grid``                  the paper's conventional search (:mod:`~redres.drivers.stage2.grid`)
``ep``                    evolutionary programming, Fogel style (:mod:`~redres.drivers.stage2.ep`)
``cma``                   CMA-ES on the chart, n − m >= 2 (:mod:`~redres.drivers.stage2.cma`)
``sweep``                 every component of a self-motion curve, n − m = 1
                          (:mod:`~redres.drivers.stage2.sweep`)
``multistart``            free-initial-pose solves from poses spread over all of Γ
                          (:mod:`~redres.drivers.stage2.multistart`)
========================  ===============================================================
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...exceptions import InvalidOptionError

__all__ = ["Method", "get_method", "method_names", "register_method"]


def _no_check(manifold, spec) -> None:
    return None


def _no_plan(manifold, count: int, rng: np.random.Generator, skip_infeasible: bool) -> None:
    return None


@dataclass(frozen=True)
class Method:
    """A registered stage-2 method.

    Attributes:
        name: The name it is selected by (``method="sweep"``).
        run: ``run(runner, manifold, count, rng, plan)``: evaluates through the
            :class:`~redres.drivers.stage2.runner.Runner`.
        counts: What its number counts: ``"grid_points"`` (per branch, or per dimension for
            n − m >= 2), ``"evaluations"`` (stage-1 solves) or ``"starts"`` (start poses).
        default: ``default(manifold) -> count`` when none is given.
        solves: ``solves(count, branches, dim) -> int``: the stage-1 solves it asks for.
        check: ``check(manifold, solver_spec)`` raises InvalidOptionError where it does not apply.
        plan: ``plan(manifold, count, rng, skip_infeasible)``: what it decides before any solve
            and an evaluation's meaning depends on (the multistart's start poses; it enters the
            checkpoint's fingerprint), or None.
        refines: ``"best"`` (the search refines its best pose), ``"minima"`` (its best local
            minima) or ``"none"`` (its solves optimize the pose already).
        needs: The optional package it imports, or None.
        rank: Where it is listed among the methods (lower first).
    """

    name: str
    run: Callable[..., None]
    counts: str
    default: Callable[[Any], int]
    solves: Callable[[int, int, int], int]
    check: Callable[[Any, Any], None] = _no_check
    plan: Callable[..., Any] = _no_plan
    refines: str = "best"
    needs: str | None = None
    rank: int = 100


_REGISTRY: dict[str, Method] = {}


def register_method(method: Method) -> Method:
    """Register a stage-2 method under ``method.name``; returns it."""
    _REGISTRY[method.name] = method
    return method


def get_method(name: str) -> Method:
    """The registered method ``name``.

    Raises:
        InvalidOptionError: No method of that name ("unknown method 'x'; choose one of: ...").
    """
    if not isinstance(name, str) or name not in _REGISTRY:
        raise InvalidOptionError(f"unknown method {name!r}; choose one of: {', '.join(method_names())}")
    return _REGISTRY[name]


def method_names() -> tuple[str, ...]:
    """The names of the registered methods, by :attr:`Method.rank` (then registration order)."""
    return tuple(sorted(_REGISTRY, key=lambda k: _REGISTRY[k].rank))
