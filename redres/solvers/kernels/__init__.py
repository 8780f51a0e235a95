r"""The compiled interval kernels of the direct method, behind one door.

Solvers, drivers, the stage-2 runner and its cluster call this package only; what is behind it
is how the kernels are made, kept and sent:

- :mod:`~redres.solvers.kernels.build`: the kernels of one problem (the interval step, its
  reverse derivative, a Hessian-vector product), generated as C and compiled into an entry;
- :mod:`~redres.solvers.kernels.model_entry`: what an entry keeps of the model (its Functions
  serialized, the verdict's compiled with the kernels);
- :mod:`~redres.solvers.kernels.store`: the on-disk cache (where it is, whose it is, an entry's
  key and files);
- :mod:`~redres.solvers.kernels.cache`: loading an entry (never a wrong one), compiling one
  (now, before a search, or in the background), and the problem's model stored with it;
- :mod:`~redres.solvers.kernels.nlp`: the direct NLP's derivatives assembled from the kernels;
- :mod:`~redres.solvers.kernels.ship`: an entry packed into bytes for an executor's workers.

The door: :func:`kernels_for` (the kernels a build uses, or None), :func:`compile_kernels`,
:func:`ensure_kernels` (before the solves of a search), :func:`serve` (whether they can evaluate
a problem), :func:`restore_model` (a process whose kernels are cached builds nothing symbolic:
the stored model is handed to the problem), :func:`package_kernels` / :func:`install_package`
and :func:`events` (shipping to workers and what happened there).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .build import COMPILE_TIMEOUT, FLAGS, MAX_KERNEL_SIZE, QUICK_FLAGS, find_compiler
from .cache import (
    BACKGROUND,
    background_allowed,
    cached_kernels,
    compile_first,
    compile_kernels,
    compile_pays_off,
    ensure_kernels,
    entry_path,
    entry_signature,
    flags_of,
    kernels_for,
    load_kernels,
    start_background_compile,
    stored_model,
)
from .nlp import Kernels, kernel_nlp
from .ship import KernelPackage, install_package, package_kernels
from .store import cache_dir, entry_key, key_material, note, resolve_mode, resolve_threads
from .store import events as _entry_events

if TYPE_CHECKING:
    from ...model.problem import Problem

__all__ = [
    "BACKGROUND",
    "COMPILE_TIMEOUT",
    "FLAGS",
    "MAX_KERNEL_SIZE",
    "QUICK_FLAGS",
    "KernelPackage",
    "Kernels",
    "background_allowed",
    "cache_dir",
    "cached_kernels",
    "compile_first",
    "compile_kernels",
    "compile_pays_off",
    "ensure_kernels",
    "entry_path",
    "entry_signature",
    "events",
    "find_compiler",
    "install_package",
    "kernel_nlp",
    "kernels_for",
    "load_kernels",
    "note",
    "package_kernels",
    "resolve_mode",
    "resolve_threads",
    "restore_model",
    "serve",
    "start_background_compile",
    "stored_model",
]


def serve(problem: Problem) -> bool:
    """Whether the kernels can evaluate the problem's intervals: their Hessian blocks are assembled
    for intervals whose inputs are distinct, increasing nodes (the first-order hold; the cubic
    hold's v_{k−1} … v_{k+2} are not)."""
    return problem.hold == "linear"


def restore_model(problem: Problem, compiled: bool | None = None) -> bool:
    """Hand the problem the model stored with its cached kernels, before anything builds one.

    Nothing happens when the problem has a model already, when ``compiled`` (or
    ``$REDRES_COMPILED``) is False (the cache is not read), or when the cache has no valid entry
    holding the model (the model is then built on first use, as always).

    Returns:
        Whether the problem's model is one restored from the cache.
    """
    if problem.has_model:
        return bool(problem.model.restored)
    try:
        if resolve_mode(compiled) is False:
            return False
    except Exception:  # a bad mode is refused by the solve that reads it
        return False
    model = stored_model(problem)
    return model is not None and bool(problem.use_model(model).restored)


def events(problem: Problem) -> list[str]:
    """What happened to the problem's cache entry in this process (loaded, discarded, received,
    compiled), one line each, in order: what a stage-2 worker reports."""
    return _entry_events(entry_key(key_material(problem, flags_of(None))))
