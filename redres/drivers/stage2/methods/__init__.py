"""The stage-2 search methods: one module each in this package, found by their module.

A method is one module here that defines how it walks the self-motion manifold and declares
itself as ``METHOD = Method(...)``: its name, its count (the option that sizes it, e.g.
``evaluations``; a new name becomes an option of :func:`~redres.search_initial_pose`), what it
plans before any solve and how that enters the checkpoint's fingerprint, how its best is
refined, and how its count is checked to resolve the answer (a lattice or a sequence,
:mod:`~redres.drivers.stage2.resolution`). Nothing else needs an edit: the registry imports
every module of this package the first time a method is asked for. A method defined elsewhere registers with
:func:`register_method`.

========================  ===============================================================
``grid``                  the paper's conventional search (:mod:`~redres.drivers.stage2.methods.grid`)
``ep``                    evolutionary programming, Fogel style (:mod:`~redres.drivers.stage2.methods.ep`)
``cma``                   CMA-ES on the chart, n − m >= 2 (:mod:`~redres.drivers.stage2.methods.cma`)
``sweep``                 every component of a self-motion curve, n − m = 1
                          (:mod:`~redres.drivers.stage2.methods.sweep`)
``multistart``            free-initial-pose solves from poses spread over all of Γ
                          (:mod:`~redres.drivers.stage2.methods.multistart`)
========================  ===============================================================
"""

from __future__ import annotations

import importlib
import pkgutil
import threading
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ....exceptions import InvalidOptionError
from ..refine import refine_best
from ..resolution import half_sequence

__all__ = ["BUILTIN_COUNTS", "Method", "count_names", "get_method", "method_names", "register_method"]

#: The counts that are fields of :class:`~redres.SearchOptions` (any other a method declares is
#: kept in ``SearchOptions.counts``).
BUILTIN_COUNTS = ("grid_points", "evaluations", "starts")


def _no_check(manifold, spec) -> None:
    return None


def _no_plan(manifold, count: int, rng: np.random.Generator, skip_infeasible: bool) -> None:
    return None


def _no_fingerprint(plan) -> tuple:
    return ()


@dataclass(frozen=True)
class Method:
    """A stage-2 method.

    Attributes:
        name: The name it is selected by (``method="sweep"``).
        run: ``run(runner, manifold, count, rng, plan)``: evaluates through the
            :class:`~redres.drivers.stage2.runner.Runner`.
        counts: The option that sizes it (``"grid_points"``: per branch, or per dimension for
            n − m >= 2; ``"evaluations"``: stage-1 solves; ``"starts"``: start poses; or a name
            of its own, which :func:`~redres.search_initial_pose` then takes).
        default: ``default(manifold) -> count`` when none is given.
        solves: ``solves(count, branches, dim) -> int``: the stage-1 solves it asks for.
        check: ``check(manifold, solver_spec)`` raises InvalidOptionError where it does not apply.
        plan: ``plan(manifold, count, rng, skip_infeasible)``: what it decides before any solve
            and an evaluation's meaning depends on (the multistart's start poses), or None.
        fingerprint: ``fingerprint(plan) -> tuple``: what of the plan (and of the method's own
            settings, e.g. an iteration cap) enters the checkpoint's fingerprint; ``()`` when an
            evaluation's α alone says what it is.
        refinement: ``refinement(runner, best_evaluation, best) -> Solution | None``: a better
            motion than ``best`` (the Solution of the best evaluation), or None; None for a method
            whose solves optimize the pose already. Default: the best pose refined
            (:func:`~redres.drivers.stage2.refine.refine_best`).
        resolution: ``resolution(evaluations, count, manifold) -> Resolution | None``: the
            coarse-to-fine check of its answer (:mod:`~redres.drivers.stage2.resolution`): by
            default the first half of its evaluations against all
            (:func:`~redres.drivers.stage2.resolution.half_sequence`); a lattice's every other
            point (:func:`~redres.drivers.stage2.resolution.half_lattice`); None: not checked.
        needs: The optional package it imports, or None.
        rank: Where it is listed among the methods (lower first).
        refines: Deprecated: ``"best"``, ``"minima"`` or ``"none"`` (use ``refinement``).
    """

    name: str
    run: Callable[..., None]
    counts: str
    default: Callable[[Any], int]
    solves: Callable[[int, int, int], int]
    check: Callable[[Any, Any], None] = _no_check
    plan: Callable[..., Any] = _no_plan
    fingerprint: Callable[[Any], tuple] = _no_fingerprint
    refinement: Callable[..., Any] | None = refine_best
    resolution: Callable[..., Any] | None = half_sequence
    needs: str | None = None
    rank: int = 100
    refines: str | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.refines is not None:
            warnings.warn(
                "Method(refines=...) is deprecated; give the refinement itself (refinement=...)",
                DeprecationWarning,
                stacklevel=3,
            )
            if self.refines not in ("best", "minima", "none"):
                raise InvalidOptionError(
                    f"unknown refines {self.refines!r}; choose one of: best, minima, none"
                )
            refinement = {"best": refine_best, "none": None, "minima": _sweep_minima}[self.refines]
            object.__setattr__(self, "refinement", refinement)
            object.__setattr__(self, "refines", None)
        if not isinstance(self.counts, str) or not self.counts.isidentifier():
            raise InvalidOptionError(
                f"method {self.name!r}: counts must be an option name, got {self.counts!r}"
            )


def _sweep_minima(runner, best_evaluation, best):
    """The refinement of ``refines="minima"`` (0.4): the sweep's, its best local minima."""
    refinement = get_method("sweep").refinement
    return None if refinement is None else refinement(runner, best_evaluation, best)


_REGISTRY: dict[str, Method] = {}
_found = threading.RLock()
_discovered = False


def _discover() -> None:
    """Import every module of this package once; each one's ``METHOD`` is registered."""
    global _discovered
    with _found:
        if _discovered:
            return
        _discovered = True
        for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
            module = importlib.import_module(f"{__name__}.{info.name}")
            method = getattr(module, "METHOD", None)
            if isinstance(method, Method) and method.name not in _REGISTRY:
                _REGISTRY[method.name] = method


def register_method(method: Method) -> Method:
    """Register a stage-2 method under ``method.name`` (replacing one of that name); returns it."""
    _discover()
    _REGISTRY[method.name] = method
    return method


def get_method(name: str) -> Method:
    """The registered method ``name``.

    Raises:
        InvalidOptionError: No method of that name ("unknown method 'x'; choose one of: ...").
    """
    _discover()
    if not isinstance(name, str) or name not in _REGISTRY:
        raise InvalidOptionError(f"unknown method {name!r}; choose one of: {', '.join(method_names())}")
    return _REGISTRY[name]


def method_names() -> tuple[str, ...]:
    """The names of the registered methods, by :attr:`Method.rank` (then registration order)."""
    _discover()
    return tuple(sorted(_REGISTRY, key=lambda k: _REGISTRY[k].rank))


def count_names() -> tuple[str, ...]:
    """Every count a registered method is sized by: :data:`BUILTIN_COUNTS`, then the others."""
    _discover()
    extra = sorted({m.counts for m in _REGISTRY.values()} - set(BUILTIN_COUNTS))
    return (*BUILTIN_COUNTS, *extra)
