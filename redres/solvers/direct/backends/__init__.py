"""The NLP backends of the direct method, one module each in this package.

A backend is a CasADi ``nlpsol`` plugin with what redres needs to know about it: the order of
variables and constraints it wants (:attr:`NLPBackend.layout`: ``"blocks"``, every node's state
then every control, as IPOPT takes any sparse NLP; ``"stages"``, stage by stage, as a solver
that exploits the multiple-shooting structure needs), its options and their defaults, how it
says that it refused one, and its own status vocabulary mapped onto redres's
(:data:`redres.STATUSES`). Adding one is one module here that defines ``BACKEND``, an instance
of an :class:`NLPBackend` subclass; it is found by its module name (no registration anywhere
else): :mod:`~redres.solvers.direct.backends.ipopt` (the default) and
:mod:`~redres.solvers.direct.backends.fatrop`.
"""

from __future__ import annotations

import importlib
import pkgutil
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca

from ....exceptions import InvalidOptionError

__all__ = [
    "DEFAULT_BACKEND",
    "LAYOUTS",
    "NLPBackend",
    "Outcome",
    "Structure",
    "backend_names",
    "get_backend",
]

#: The backend of a direct solve unless another is named.
DEFAULT_BACKEND = "ipopt"
#: The variable and constraint orders the transcription can give (see the module docstring).
LAYOUTS = ("blocks", "stages")


@dataclass(frozen=True)
class Structure:
    """The stage structure of an NLP in the ``"stages"`` layout (what fatrop calls it).

    Attributes:
        nx: States per stage, length N + 1.
        nu: Controls per stage, length N + 1.
        ng: Constraints per stage besides the dynamics, length N + 1.
        equality: Per constraint of g, whether it is an equality.
    """

    nx: tuple[int, ...]
    nu: tuple[int, ...]
    ng: tuple[int, ...]
    equality: tuple[bool, ...]

    @property
    def N(self) -> int:
        """The number of intervals."""
        return len(self.nx) - 1


@dataclass(frozen=True)
class Outcome:
    """How a solve ended, in the backend's words and in redres's.

    Attributes:
        raw: The backend's own status (``Solve_Succeeded``, ``MaxIterExceeded``, ...).
        status: A word of :data:`redres.STATUSES`.
        message: A sentence about it.
        iterations: The backend's iteration count.
    """

    raw: str
    status: str
    message: str
    iterations: int


class NLPBackend:
    """An NLP backend (subclass it in a module of this package, and name the instance ``BACKEND``).

    Attributes:
        name: The name a solve selects it by (``backend="fatrop"``).
        plugin: CasADi's ``nlpsol`` plugin.
        layout: The order of variables and constraints it needs (:data:`LAYOUTS`).
        kernels: Whether it runs on the compiled kernels' derivatives (``grad_f``, ``jac_g``,
            ``hess_lag`` of the kernel NLP).
        thread_safe: Whether threads may call one built solver at once (each call on a memory
            object of its own); otherwise its calls are serialized.
        watched: Whether its solves are watched at every iteration
            (:mod:`redres.solvers.direct.watch`: ``nlpsol``'s ``iteration_callback``).
        defaults: Its options unless the caller's override them.
        statuses: Its raw status -> (a word of :data:`redres.STATUSES`, a message).
    """

    name: ClassVar[str]
    plugin: ClassVar[str]
    layout: ClassVar[str] = "blocks"
    kernels: ClassVar[bool] = True
    thread_safe: ClassVar[bool] = True
    watched: ClassVar[bool] = False
    defaults: ClassVar[Mapping[str, Any]] = {}
    statuses: ClassVar[Mapping[str, tuple[str, str]]] = {}

    def available(self) -> bool:
        """Whether this CasADi has the plugin."""
        return bool(ca.has_nlpsol(self.plugin))

    def __init__(self) -> None:
        #: Serializes the calls of a backend that is not thread-safe.
        self.lock = threading.Lock()

    def settings(self, options: Mapping[str, Any] | None, max_iter: int | None) -> dict:
        """The options of a build: :attr:`defaults`, the caller's ``options`` over them, then
        ``max_iter`` (the iteration cap, when given)."""
        out = dict(self.defaults) | dict(options or {})
        if max_iter is not None:
            out["max_iter"] = max_iter
        return out

    def nlpsol_options(self, settings: dict, structure: Structure | None) -> dict:
        """The plugin's part of ``nlpsol``'s options (``{"ipopt": settings}``, ...)."""
        return {self.plugin: settings}

    def check(self, settings: dict, given_as: str) -> None:
        """Refuse options before the build (for a plugin that reads them only when it solves).

        Raises:
            InvalidOptionError: Naming the option and ``given_as``.
        """

    def refused(self, settings: dict, err: RuntimeError, given_as: str) -> str:
        """The message for options that ``nlpsol`` refused when the solver was made (``given_as``:
        the argument that gave them, e.g. ``"solver_options"``)."""
        return f"{self.name} refused {given_as}: {str(err).strip().splitlines()[-1]}"

    def outcome(self, stats: dict) -> Outcome:
        """How a solve ended, from its statistics."""
        raw = str(stats.get("return_status", "unknown"))
        status, message = self.statuses.get(raw, ("failed", f"{self.name} did not converge: {raw}"))
        return Outcome(raw, status, message, int(stats.get("iter_count", 0)))


_BACKENDS: dict[str, NLPBackend] = {}
_found = threading.Lock()


def _discover() -> dict[str, NLPBackend]:
    """Every module of this package that defines ``BACKEND``, by the backend's name (once)."""
    with _found:
        if not _BACKENDS:
            for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
                module = importlib.import_module(f"{__name__}.{info.name}")
                backend = getattr(module, "BACKEND", None)
                if isinstance(backend, NLPBackend):
                    _BACKENDS[backend.name] = backend
        return _BACKENDS


def backend_names() -> tuple[str, ...]:
    """The names of the NLP backends, the default first."""
    names = sorted(_discover())
    return tuple(sorted(names, key=lambda n: n != DEFAULT_BACKEND))


def get_backend(name: str) -> NLPBackend:
    """The backend ``name``.

    Raises:
        InvalidOptionError: No backend of that name ("unknown backend 'x'; choose one of: ...").
    """
    found = _discover()
    if not isinstance(name, str) or name not in found:
        raise InvalidOptionError(f"unknown backend {name!r}; choose one of: {', '.join(backend_names())}")
    return found[name]
