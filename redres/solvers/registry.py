"""One interface for every stage-1 solver, registered by name with what it can do.

A solver is a function ``solve(problem, *, theta0=None, initial_guess=None, max_iter=None,
tolerances=None, **options) -> Solution``: it solves stage 1 (θ(t₀) given) and returns the one
result type, :class:`~redres.Solution`. A module that adds a solver defines that function and
registers a :class:`SolverSpec` for it with one line, :func:`register_solver` (as qpsolvers adds
a backend):

- ``"direct"``: :func:`~redres.solve_direct` (multiple shooting, an NLP backend: IPOPT or fatrop);
- ``"indirect"``: :func:`~redres.solve_indirect` (the paper's Pontryagin method and its faster
  variants).

The spec *declares* what the solver can do (its options, a free initial pose, hard constraints,
compiled kernels, what it warm-starts from, its iteration cap in a search). The drivers
(:func:`~redres.solve_feasible`, :func:`~redres.search_initial_pose`,
:func:`~redres.convergence_study`) select a solver by its name and ask its spec, never the name
and never the function's signature.
"""

from __future__ import annotations

import importlib
import threading
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..exceptions import InvalidOptionError

__all__ = [
    "BUILTIN_SOLVERS",
    "COMMON_OPTIONS",
    "DEFAULT_SOLVER",
    "HARD_OPTIONS",
    "WARM_STARTS",
    "SolverSpec",
    "get_solver",
    "register_solver",
    "search_caps",
    "solver_names",
]

#: The keyword arguments every registered solver takes.
COMMON_OPTIONS = ("theta0", "initial_guess", "max_iter", "tolerances")
#: The options a solver with ``hard_constraints`` takes for them (see :class:`SolverSpec`).
HARD_OPTIONS = ("constraints", "closure", "hard_instants")
#: What an ``initial_guess`` may be: node controls V (N+1, n − m), or a whole Solution.
WARM_STARTS = ("controls", "solution")
#: The solver a driver uses when none is named.
DEFAULT_SOLVER = "direct"
#: The stage-2 iteration caps that every search fingerprint of redres 0.4 held, of the two solvers
#: it had (whichever ran): kept in the fingerprint beside the cap of the solver that runs, so
#: that a checkpoint written by 0.4 is resumed (see :func:`search_caps`).
LEGACY_SEARCH_CAPS = {"direct": 300, "indirect": 1000}


@dataclass(frozen=True)
class SolverSpec:
    """A registered stage-1 solver and what it can do.

    Attributes:
        name: The name it is selected by (``solver="direct"``).
        solve: ``solve(problem, *, theta0, initial_guess, max_iter, tolerances, **options)``.
        options: The keyword options ``solve`` takes besides :data:`COMMON_OPTIONS`; drivers
            refuse any other before any work (:meth:`check_options`).
        search_options: The options of each stage-1 solve inside a stage-2 search or a driver
            (e.g. ``{"variant": "lbfgs"}``), under the caller's.
        search_max_iter: The iteration cap (``max_iter``) of each stage-1 solve inside a
            stage-2 search; part of the search's fingerprint.
        free_initial_pose: ``solve(..., free_initial_pose=True)`` optimizes θ(t₀) on the
            self-motion manifold itself (the Solution starts at the pose it found); otherwise a
            search refines a pose by descent along Γ.
        hard_constraints: ``solve(..., constraints="hard", closure="exact" | "penalty",
            hard_instants=...)`` imposes the limits as inequalities (:data:`HARD_OPTIONS`), the
            fallback of :func:`~redres.solve_feasible`.
        compiled_kernels: ``solve(..., compiled=None | True | False)`` runs on the compiled
            interval kernels (:mod:`redres.solvers.kernels`) where they serve the problem; a
            search compiles them first when that pays and ships them to its workers.
        kernel_problem: ``kernel_problem(problem, options)``: the problem whose compiled kernels
            a solve of ``problem`` with ``options`` runs on first (a screening solver's problem
            without its pairs); a search compiles and ships those. None: ``problem`` itself.
        warm_start: What ``initial_guess`` may be (:data:`WARM_STARTS`): ``"controls"`` (node
            controls V), ``"solution"`` (a Solution on the problem's grid, its states too where
            the solver uses them); :meth:`guess` gives the one a solver takes.
        description: One line about it, for listings.
    """

    name: str
    solve: Callable[..., Any]
    options: tuple[str, ...] = ()
    search_options: Mapping[str, Any] = field(default_factory=dict)
    search_max_iter: int = 300
    free_initial_pose: bool = False
    hard_constraints: bool = False
    compiled_kernels: bool = False
    kernel_problem: Callable[[Any, Mapping[str, Any]], Any] | None = None
    warm_start: tuple[str, ...] = WARM_STARTS
    description: str = ""

    def kernels_of(self, problem, options: Mapping[str, Any]):
        """The problem whose kernels a solve of ``problem`` with ``options`` runs on
        (:attr:`kernel_problem`)."""
        return problem if self.kernel_problem is None else self.kernel_problem(problem, options)

    def takes(self, option: str) -> bool:
        """Whether ``solve`` takes the keyword ``option`` (a common one or one it declares)."""
        return option in COMMON_OPTIONS or option in self.options

    def accepts(self, option: str) -> bool:
        """Deprecated alias of :meth:`takes` (it read the function's signature before 0.5)."""
        warnings.warn(
            "SolverSpec.accepts is deprecated; use SolverSpec.takes (or a declared capability)",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.takes(option)

    def check_options(self, options: Mapping[str, Any], where: str) -> None:
        """Refuse, before any work, options that ``solve`` does not take.

        Raises:
            InvalidOptionError: Naming the unknown options and the ones ``solve`` takes.
        """
        bad = sorted(k for k in options if not self.takes(k))
        if bad:
            raise InvalidOptionError(
                f"{where}: the {self.name} solver has no option(s) {', '.join(map(repr, bad))}; "
                f"it takes: {', '.join((*COMMON_OPTIONS, *self.options))}"
            )

    def guess(self, solution) -> Any:
        """What to pass as ``initial_guess`` to warm-start from ``solution`` (a Solution, or None):
        the Solution itself where the solver takes one, else its node controls."""
        if solution is None or "solution" in self.warm_start:
            return solution
        return getattr(solution, "v", solution)

    def __call__(self, problem, **options):
        """``solve(problem, **(search_options | options))``."""
        return self.solve(problem, **(dict(self.search_options) | options))


_REGISTRY: dict[str, SolverSpec] = {}
#: The modules that register the built-in solvers, in the order they are listed: imported the first
#: time the registry is read or written (``import redres`` imports none of them).
BUILTIN_SOLVERS = ("redres.solvers.direct.solve", "redres.solvers.indirect")
_found = threading.RLock()
_discovered = False


def _discover() -> None:
    """Import the modules of :data:`BUILTIN_SOLVERS` once; each registers its solver."""
    global _discovered
    with _found:
        if _discovered:
            return
        _discovered = True
        for module in BUILTIN_SOLVERS:
            importlib.import_module(module)


#: The options each declared capability needs the solver to take.
_NEEDS = {
    "free_initial_pose": ("free_initial_pose",),
    "hard_constraints": HARD_OPTIONS,
    "compiled_kernels": ("compiled",),
}


def register_solver(spec: SolverSpec) -> SolverSpec:
    """Register a solver under ``spec.name`` (replacing one of that name); returns ``spec``.

    Raises:
        InvalidOptionError: A declared capability whose options the spec does not declare (e.g.
            ``compiled_kernels=True`` without the option ``compiled``), or a warm start that is
            not one of :data:`WARM_STARTS`.
    """
    for capability, needed in _NEEDS.items():
        missing = [k for k in needed if getattr(spec, capability) and k not in spec.options]
        if missing:
            raise InvalidOptionError(
                f"solver {spec.name!r} declares {capability}=True but not its option(s) {', '.join(missing)}"
            )
    if not spec.warm_start or set(spec.warm_start) - set(WARM_STARTS):
        raise InvalidOptionError(
            f"solver {spec.name!r}: warm_start must be some of {', '.join(WARM_STARTS)}, "
            f"got {spec.warm_start!r}"
        )
    _discover()  # the built-in solvers first, so that a spec registered now replaces theirs
    _REGISTRY[spec.name] = spec
    return spec


def get_solver(name: str) -> SolverSpec:
    """The registered solver ``name``.

    Raises:
        InvalidOptionError: No solver of that name ("unknown solver 'x'; choose one of: ...").
    """
    _discover()
    if not isinstance(name, str) or name not in _REGISTRY:
        raise InvalidOptionError(f"unknown solver {name!r}; choose one of: {', '.join(solver_names())}")
    return _REGISTRY[name]


def solver_names(**capabilities: bool) -> tuple[str, ...]:
    """The names of the registered solvers; with ``capabilities`` (e.g. ``free_initial_pose=True``)
    those whose spec declares them."""
    _discover()
    return tuple(
        name
        for name, spec in _REGISTRY.items()
        if all(getattr(spec, k) == v for k, v in capabilities.items())
    )


def search_caps(name: str) -> dict[str, int]:
    """The iteration caps a stage-2 search of solver ``name`` is fingerprinted by: its own
    ``search_max_iter`` over :data:`LEGACY_SEARCH_CAPS` (so a search of the built-in solvers at
    their caps keeps the fingerprint it had in 0.4; registering or changing another solver never
    changes it)."""
    return LEGACY_SEARCH_CAPS | {name: get_solver(name).search_max_iter}
