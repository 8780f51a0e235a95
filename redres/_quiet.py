"""Solves that keep their progress to themselves while a job that reports its own runs.

A long direct solve prints a progress line now and then (:mod:`redres.solvers.direct.watch`); a
stage-2 search runs many solves, on several threads, under a progress bar of its own, where those
lines would break the bar. :func:`quiet_solves` marks such a job (process-wide: the search's
solves run on its executor's threads), :func:`solves_quiet` is what a solve asks.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

__all__ = ["quiet_solves", "solves_quiet"]

_LOCK = threading.Lock()
_JOBS = 0


@contextlib.contextmanager
def quiet_solves() -> Iterator[None]:
    """While this runs, :func:`solves_quiet` is True (jobs nest and overlap)."""
    global _JOBS
    with _LOCK:
        _JOBS += 1
    try:
        yield
    finally:
        with _LOCK:
            _JOBS -= 1


def solves_quiet() -> bool:
    """Whether a job that reports its own progress is running in this process."""
    return _JOBS > 0
