"""One interface for every stage-1 solver, registered by name.

A solver is a function ``solve(problem, *, theta0=None, initial_guess=None, max_iter=None,
tolerances=None, **options) -> Solution``: it solves stage 1 (θ(t₀) given) and returns the one
result type, :class:`~redres.Solution`. A module that adds a solver defines that function and
registers it with one line, :func:`register_solver` (as qpsolvers adds a backend):

- ``"direct"``: :func:`~redres.solve_direct` (IPOPT, multiple shooting);
- ``"indirect"``: :func:`~redres.solve_indirect` (the paper's Pontryagin method and its faster
  variants).

The drivers (:func:`~redres.solve_feasible`, :func:`~redres.search_initial_pose`,
:func:`~redres.convergence_study`) select a solver by its name, here, and never translate
"direct or indirect" by hand.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ..exceptions import InvalidOptionError

__all__ = ["SolverSpec", "get_solver", "register_solver", "solver_names"]

#: The keyword arguments every registered solver takes.
COMMON_OPTIONS = ("theta0", "initial_guess", "max_iter", "tolerances")


@dataclass(frozen=True)
class SolverSpec:
    """A registered stage-1 solver.

    Attributes:
        name: The name it is selected by (``solver="direct"``).
        solve: ``solve(problem, *, theta0, initial_guess, max_iter, tolerances, **options)``.
        search_options: The options of each stage-1 solve inside a stage-2 search or a driver
            (e.g. ``{"method": "lbfgs"}``), under the caller's.
        search_max_iter: The iteration limit of each stage-1 solve inside a stage-2 search.
        free_initial_pose: Whether ``solve`` can optimize θ(t₀) on the self-motion manifold itself
            (``free_initial_pose=True``); otherwise a search refines the pose by descent along Γ.
        hard_constraints: Whether ``solve`` can impose the limits as inequalities
            (``constraints="hard"``).
    """

    name: str
    solve: Callable[..., Any]
    search_options: Mapping[str, Any] = field(default_factory=dict)
    search_max_iter: int = 300
    free_initial_pose: bool = False
    hard_constraints: bool = False

    @property
    def options(self) -> tuple[str, ...]:
        """The keyword options ``solve`` takes (from its signature)."""
        params = inspect.signature(self.solve).parameters.values()
        return tuple(
            p.name for p in params if p.kind is inspect.Parameter.KEYWORD_ONLY or p.default is not p.empty
        )

    def accepts(self, option: str) -> bool:
        """Whether ``solve`` takes the keyword ``option`` (any, for a wrapper ``f(*args, **kwargs)``)."""
        params = list(inspect.signature(self.solve).parameters.values())
        named = [p for p in params if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
        wrapper = all(p.kind is p.POSITIONAL_ONLY or p.default is p.empty for p in named) and any(
            p.kind is p.VAR_KEYWORD for p in params
        )  # f(problem, **options) or f(*args, **kwargs): passes every option on
        return option in self.options or wrapper

    def check_options(self, options: Mapping[str, Any], where: str) -> None:
        """Refuse, before any work, options that ``solve`` does not take.

        Raises:
            InvalidOptionError: Naming the unknown options and the ones ``solve`` takes.
        """
        bad = sorted(k for k in options if not self.accepts(k))
        if bad:
            raise InvalidOptionError(
                f"{where}: the {self.name} solver has no option(s) {', '.join(map(repr, bad))}; "
                f"it takes: {', '.join(self.options)}"
            )

    def __call__(self, problem, **options):
        """``solve(problem, **(search_options | options))``."""
        return self.solve(problem, **(dict(self.search_options) | options))


_REGISTRY: dict[str, SolverSpec] = {}


def register_solver(spec: SolverSpec) -> SolverSpec:
    """Register a solver under ``spec.name`` (replacing one of that name); returns ``spec``.

    Raises:
        InvalidOptionError: ``spec.solve`` does not take the common keyword options
            (:data:`COMMON_OPTIONS`).
    """
    missing = [k for k in COMMON_OPTIONS if not spec.accepts(k)]
    if missing:
        raise InvalidOptionError(f"solver {spec.name!r} must take the keyword option(s) {', '.join(missing)}")
    _REGISTRY[spec.name] = spec
    return spec


def get_solver(name: str) -> SolverSpec:
    """The registered solver ``name``.

    Raises:
        InvalidOptionError: No solver of that name ("unknown solver 'x'; choose one of: ...").
    """
    if not isinstance(name, str) or name not in _REGISTRY:
        raise InvalidOptionError(f"unknown solver {name!r}; choose one of: {', '.join(solver_names())}")
    return _REGISTRY[name]


def solver_names() -> tuple[str, ...]:
    """The names of the registered solvers."""
    return tuple(_REGISTRY)
