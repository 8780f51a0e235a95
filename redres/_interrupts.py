"""Ctrl-C for long jobs: a SIGINT handler that can mute repeats, and interrupts hidden in SystemErrors.

In the main thread CasADi runs Python's signal handlers between IPOPT's iterations; when one
raises (Ctrl-C), IPOPT stops early. A Ctrl-C that arrives inside another CasADi call can surface
as a ``SystemError`` ("returned a result with an exception set") whose cause is the
``KeyboardInterrupt`` (7 of 30 Ctrl-C during ``solve_indirect``, measured): :func:`is_interrupt`
recognizes it and :func:`raise_interrupts` turns it back into a ``KeyboardInterrupt``.
:func:`sigint_guard` makes the first Ctrl-C of a long job (a stage-2 search) raise and ignores
the ones after it until the job has wrapped up; :func:`sigint_count` counts the SIGINTs its
handler saw (a solver checks whether one arrived during a call).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["is_interrupt", "raise_interrupts", "sigint_count", "sigint_guard"]


class _Sigint:
    """SIGINTs seen by :func:`_handler`, and from which count on they stop raising."""

    count = 0
    mute_after: int | None = None


def _handler(signum, frame) -> None:
    _Sigint.count += 1
    if _Sigint.mute_after is None or _Sigint.count <= _Sigint.mute_after:
        raise KeyboardInterrupt


@contextlib.contextmanager
def sigint_guard(first_only: bool = False) -> Iterator[None]:
    """Count SIGINTs (Ctrl-C) while the block runs; each raises ``KeyboardInterrupt`` as usual.

    Only in the main thread, and only when Python's default SIGINT handler (or this guard's) is
    installed: a handler of the user's is left alone. The previous handler is restored on exit.

    Args:
        first_only: Only the first SIGINT inside the block raises; later ones are counted and
            ignored until the block ends (so that a repeated Ctrl-C cannot break the wrap-up of
            an interrupted job). An enclosing guard's choice wins.
    """
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGINT) not in (
        signal.default_int_handler,
        _handler,
    ):
        yield
        return
    previous = signal.signal(signal.SIGINT, _handler)
    mute = _Sigint.mute_after
    if first_only and mute is None:
        _Sigint.mute_after = _Sigint.count + 1
    try:
        yield
    finally:
        _Sigint.mute_after = mute
        signal.signal(signal.SIGINT, previous)


def sigint_count() -> int:
    """How many SIGINTs the handler of :func:`sigint_guard` has seen in this process."""
    return _Sigint.count


def is_interrupt(err: BaseException) -> bool:
    """Whether ``err`` is a Ctrl-C: a ``KeyboardInterrupt``, or a ``SystemError`` caused by one."""
    seen: set[int] = set()
    link: BaseException | None = err
    while isinstance(link, SystemError) and id(link) not in seen:
        seen.add(id(link))
        link = link.__cause__ or link.__context__
    return isinstance(link, KeyboardInterrupt)


@contextlib.contextmanager
def raise_interrupts() -> Iterator[None]:
    """Re-raise a ``SystemError`` that :func:`is_interrupt` recognizes as ``KeyboardInterrupt``."""
    try:
        yield
    except SystemError as err:
        if is_interrupt(err):
            raise KeyboardInterrupt from None
        raise
