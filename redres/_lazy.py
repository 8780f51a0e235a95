"""Lazy package attributes (PEP 562): a package's public names imported on first use.

``import redres`` imports nothing but the package itself; ``redres.Problem`` (or ``from redres
import Problem``) imports the module that defines it the first time it is asked for, and keeps the
name in the package. A package declares, once, where each of its names lives and which
submodules it has::

    __getattr__, __dir__ = lazy_attributes(
        __name__, globals(), {"Problem": ".problem"}, submodules=("checks", "problem")
    )

and imports the same names under ``if TYPE_CHECKING:`` for the type checkers (a test checks that
both say the same).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Mapping, MutableMapping
from typing import Any

__all__ = ["lazy_attributes"]


def lazy_attributes(
    package: str,
    namespace: MutableMapping[str, Any],
    names: Mapping[str, str],
    submodules: Iterable[str] = (),
    fallback: Callable[[str], Any] | None = None,
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module ``__getattr__`` and ``__dir__`` of a package whose names load on first use.

    Args:
        package: The package's ``__name__``.
        namespace: The package's ``globals()``: a name, once imported, is kept there (the next
            lookup does not reach ``__getattr__``).
        names: Each public name -> the module it is imported from, relative to the package
            (``".problem"``) or absolute.
        submodules: The package's submodules, imported on first use as attributes too
            (``redres.examples``).
        fallback: ``fallback(name)`` for any other name (a deprecated spelling that warns), which
            raises AttributeError itself where it knows no such name.

    Returns:
        ``(__getattr__, __dir__)`` to assign at the package's top level.
    """
    subs = frozenset(submodules)

    def __getattr__(name: str) -> Any:
        if name in names:
            value = getattr(importlib.import_module(names[name], package), name)
        elif name in subs:
            value = importlib.import_module(f"{package}.{name}")
        elif fallback is not None:
            return fallback(name)
        else:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(names) | subs)

    return __getattr__, __dir__
