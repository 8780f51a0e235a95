"""Calling CasADi's NLP solvers safely from threads and under Ctrl-C.

**Threads.** CasADi releases the GIL inside Function calls (threads solving on separate solver
instances run in parallel), so a lock would serialize the solves. Instead: an ordinary call
``f(...)`` evaluates on the Function's memory object 0. A plain SX or MX Function keeps nothing
there that a call depends on (work vectors are allocated per call), so the model's Functions need
no lock; an ``nlpsol`` keeps its IPOPT application, work vectors and statistics in that memory,
and four threads calling one solver aborted the process (``free(): invalid pointer``).
:func:`call_nlpsol` evaluates through a ``casadi.FunctionBuffer``, which checks out a memory
object of its own for the call (and releases it after), so threads share one solver without a
lock, solve in parallel, and each gets its own statistics (a backend whose solver creation is
not thread-safe serializes its calls itself: :attr:`NLPBackend.thread_safe
<redres.solvers.direct.backends.NLPBackend.thread_safe>`).

**Ctrl-C.** IPOPT catches SIGINT inside a solve and stops with ``NonIpopt_Exception_Thrown``: a
plain call returns as if the solve had ended. :func:`call_nlpsol` raises the interrupt instead
(:mod:`redres._interrupts`), so that an interrupted solve never passes for a finished one.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .._casadi import bound_buffer
from .._interrupts import sigint_count, sigint_guard

__all__ = ["call_nlpsol"]


def _nonzeros(value, nnz: int, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    a = np.ascontiguousarray(a.ravel(order="F") if a.ndim > 1 else a.reshape(-1))
    if a.size != nnz:
        raise ValueError(f"input {name!r} has {a.size} entries; the solver needs {nnz}")
    return a


def call_nlpsol(solver: ca.Function, **inputs) -> tuple[dict[str, ca.DM], dict]:
    """Evaluate an ``nlpsol`` on a memory object of its own; safe to call from several threads.

    Args:
        solver: The nlpsol Function (dense inputs).
        **inputs: Its inputs by name (``x0``, ``lbx``, ...), dense arrays; the others take the
            solver's defaults.

    Returns:
        ``(outputs, stats)``: the outputs by name (as a plain call returns them) and this
        call's statistics (``solver.stats()`` of the call).

    Raises:
        KeyboardInterrupt: A Ctrl-C arrived during the solve (IPOPT stopped early); whatever a
            signal handler raised inside the solve is re-raised likewise.
        RuntimeError: The evaluation failed (as a plain call would).
        ValueError: An input the solver does not have, or of the wrong size (a bug of the caller).
    """
    names = solver.name_in()
    unknown = set(inputs) - set(names)
    if unknown:
        raise ValueError(f"{solver.name()} has no input(s) {sorted(unknown)}; its inputs: {names}")
    args = [
        _nonzeros(inputs[name], solver.nnz_in(i), name)
        if name in inputs
        else np.full(solver.nnz_in(i), solver.default_in(i))
        for i, name in enumerate(names)
    ]
    outs = [np.zeros(solver.nnz_out(i)) for i in range(solver.n_out())]
    buffer, evaluate = bound_buffer(solver, args, outs)
    seen = sigint_count()
    with sigint_guard():
        try:
            evaluate()
        except SystemError as err:
            # a signal handler raised inside the solve: CasADi stopped IPOPT and returned with
            # the handler's exception still set, which Python reports as the cause
            if isinstance(err.__cause__, BaseException):
                raise err.__cause__.with_traceback(None) from None
            raise
    if sigint_count() != seen:  # a SIGINT reached the solve but nothing raised it
        raise KeyboardInterrupt
    if buffer.ret() != 0:
        raise RuntimeError(f"evaluation of {solver.name()} failed (return code {buffer.ret()})")
    stats = buffer.stats()
    return {name: ca.DM(solver.sparsity_out(i), outs[i]) for i, name in enumerate(solver.name_out())}, stats
