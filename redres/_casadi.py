"""Calling and hashing CasADi Functions (private helpers of every layer).

- :func:`bound_buffer` binds a Function's inputs and outputs to numpy arrays through a
  ``casadi.FunctionBuffer``, which evaluates on a memory object of its own;
- :func:`evaluate` calls a Function on numbers through such a buffer, kept per thread and
  Function, without CasADi's per-call conversions of every argument and result;
- :func:`function_hash` is the content hash that fingerprints are made of.
"""

from __future__ import annotations

import hashlib
import threading
import weakref
from collections.abc import Callable, Sequence
from typing import Any, cast

import casadi as ca
import numpy as np

__all__ = ["bound_buffer", "evaluate", "function_hash"]


def bound_buffer(
    f: ca.Function, args: Sequence[np.ndarray], results: Sequence[np.ndarray]
) -> tuple[Any, Callable[[], None]]:
    """A buffer of ``f`` (``Function.buffer``: a memory object of its own) reading its inputs from
    ``args`` and writing its outputs into ``results``.

    Args:
        f: The Function.
        args: One contiguous float array per input, of its number of nonzeros (column-major).
        results: One contiguous float array per output, likewise.

    Returns:
        ``(buffer, run)``: the ``FunctionBuffer`` (its ``ret()`` is 0 after a good call, its
        ``stats()`` the call's statistics) and the callable that evaluates it. The arrays must
        outlive both.
    """
    buffer, run = f.buffer()
    for i, a in enumerate(args):
        buffer.set_arg(i, a.data)  # type: ignore[call-arg]  # the stub asks a size the binding infers
    for i, r in enumerate(results):
        buffer.set_res(i, r.data)  # type: ignore[call-arg]  # the stub asks a size the binding infers
    return buffer, run


_buffers = threading.local()  # per thread: Function -> its evaluation buffer


def evaluate(f: ca.Function, *args) -> list[np.ndarray]:
    """``f`` at numbers, its outputs as dense numpy arrays (the values ``np.array(f(*args))`` gives).

    Through a buffer of preallocated arrays kept per thread and Function (:func:`bound_buffer`),
    so that a call costs microseconds rather than CasADi's conversions of every argument and
    result: the tracing of a self-motion manifold calls the task error tens of thousands of times.
    """
    cache = getattr(_buffers, "cache", None)
    if cache is None:
        cache = _buffers.cache = weakref.WeakKeyDictionary()
    slot = cache.get(f)
    if slot is None:
        ins = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        outs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        buffer, run = bound_buffer(f, ins, outs)
        # shape, and (rows, cols) of the nonzeros (column-major: CasADi's order) unless dense
        where = [
            [(sp.shape, None if sp.is_dense() else sp.get_triplet()) for sp in sparsities]
            for sparsities in (
                [f.sparsity_in(i) for i in range(f.n_in())],
                [f.sparsity_out(i) for i in range(f.n_out())],
            )
        ]
        slot = cache[f] = (buffer, run, ins, outs, *where)
    buffer, run, ins, outs, where_in, where_out = cast(tuple[Any, Any, list, list, list, list], slot)
    for a, x, (shape, nz) in zip(ins, args, where_in, strict=True):
        x = np.asarray(x, float)
        a[:] = x.ravel(order="F") if nz is None else x.reshape(shape, order="F")[nz]
    run()
    if buffer.ret() != 0:
        raise RuntimeError(f"evaluation of {f.name()} failed (return code {buffer.ret()})")
    result = []
    for r, (shape, nz) in zip(outs, where_out, strict=True):
        if nz is None:
            result.append(r.reshape(shape, order="F").copy())
        else:
            dense = np.zeros(shape)
            dense[nz] = r
            result.append(dense)
    return result


def function_hash(*items) -> str:
    """A short content hash (16 hex digits) of CasADi Functions, arrays and plain values.

    Functions are hashed by their serialized form, arrays by dtype, shape and bytes, everything
    else by ``repr``; two objects with equal hashes give the same results.
    """
    h = hashlib.sha256()
    for x in items:
        if isinstance(x, ca.Function):
            h.update(x.serialize().encode())
        elif isinstance(x, np.ndarray):
            h.update(f"{x.dtype}{x.shape}".encode() + np.ascontiguousarray(x).tobytes())
        else:
            h.update(repr(x).encode())
        h.update(b"\x00")
    return h.hexdigest()[:16]
