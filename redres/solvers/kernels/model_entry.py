"""What a cache entry keeps of the problem's model beside its kernels: the model's Functions
serialized with its other fields encoded (:func:`model_blob`, so that a process finding the entry
builds nothing symbolic), and the Functions a Solution's sampling and verdict run on, compiled into
the entry's library with the kernels (:func:`verdict_functions`)."""

from __future__ import annotations

import hashlib
import warnings
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ...results.measurement import measure
from .store import note

if TYPE_CHECKING:
    from ...model.problem import Problem

__all__ = ["VERDICT_SHARE", "decode_value", "encode_value", "model_blob", "verdict_functions"]


def model_blob(problem: Problem) -> tuple[bytes, dict] | None:
    """The problem's model as the ``.model`` file of an entry and its metadata, or None (with a
    one-line note) when a field of the model cannot be stored.

    The model's Functions (:meth:`~redres.Model.export`), its sampler and the verdict's measures
    (built here first, as a solve's verdict builds them) are serialized one after the other;
    the metadata give each one's offset, size and sha256, and the model's other fields.
    """
    model = problem.model
    theta = np.zeros((problem.N + 1, problem.n)) + (0.1 if problem.theta0 is None else problem.theta0)
    with warnings.catch_warnings():  # the measures at a made-up motion: only their Functions matter
        warnings.simplefilter("ignore")
        measure(problem, theta, np.zeros((problem.N + 1, model.redundancy)))
    functions, memo, values = model.export()
    try:
        encoded = encode_value(values)
    except TypeError as e:
        note("model-fields", f"redres: the model is not stored with its kernels ({e}); a process builds it")
        return None
    parts: list[bytes] = []
    index: dict[str, list[dict]] = {"functions": [], "memo": []}
    offset = 0
    for kind, items in (("functions", functions.items()), ("memo", memo.items())):
        for name, f in items:
            if kind == "memo" and not all(isinstance(x, str | int | bool) for x in name):
                continue
            data = f.serialize().encode()
            sha = hashlib.sha256(data).hexdigest()
            index[kind].append({"name": name, "offset": offset, "size": len(data), "sha256": sha})
            parts.append(data)
            offset += len(data)
    return b"".join(parts), {"index": index, "values": encoded}


#: The verdict's Functions compiled with the kernels may add at most this share of the kernels'
#: instructions (the compile's time grows with them): a work cell's measures of many pairs stay
#: interpreted where they would lengthen the compile more.
VERDICT_SHARE = 0.25


def verdict_functions(problem: Problem, kernels: tuple[ca.Function, ...]) -> dict[tuple, ca.Function]:
    """The Functions a Solution's sampling and verdict run on (the model's samplers, then the
    verdict's measures, as :meth:`~redres.Model.memo` keeps them, by key), as many SX Functions as
    fit in :data:`VERDICT_SHARE` of the ``kernels``' instructions, renamed for the library
    (``sampler_1_0_0``, ``verdict_measures``): compiled with the kernels, a cached solve's
    Solution samples and judges on them."""
    budget = VERDICT_SHARE * sum(k.n_instructions() for k in kernels)
    memo = problem.model.export()[1]
    keys = [*sorted((k for k in memo if k[:1] == ("sampler",)), key=str), ("verdict_measures",)]
    out = {}
    for key in keys:
        f = memo.get(key)
        if f is None or not f.is_a("SXFunction") or f.n_instructions() > budget:
            continue
        budget -= f.n_instructions()
        name = "_".join(str(int(x)) if isinstance(x, bool) else str(x) for x in key)
        ins = f.sx_in()
        out[key] = ca.Function(name, ins, f.call(ins), f.name_in(), f.name_out(), {"cse": True})
    return out


def encode_value(value):
    """A model field as JSON (tuples, arrays and numpy scalars tagged); TypeError for anything else."""
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, tuple):
        return {"tuple": [encode_value(v) for v in value]}
    if isinstance(value, list):
        return [encode_value(v) for v in value]
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        return {"dict": {k: encode_value(v) for k, v in value.items()}}
    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return {"ndarray": value.ravel().tolist(), "dtype": str(value.dtype), "shape": list(value.shape)}
    if isinstance(value, np.generic):
        return {"scalar": value.item(), "dtype": str(value.dtype)}
    raise TypeError(f"a field of type {type(value).__name__}")


def decode_value(value):
    """The model field that :func:`encode_value` wrote."""
    if isinstance(value, list):
        return [decode_value(v) for v in value]
    if not isinstance(value, dict):
        return value
    if "tuple" in value:
        return tuple(decode_value(v) for v in value["tuple"])
    if "dict" in value:
        return {k: decode_value(v) for k, v in value["dict"].items()}
    if "ndarray" in value:
        return np.array(value["ndarray"], dtype=value["dtype"]).reshape(value["shape"])
    return np.array(value["scalar"], dtype=value["dtype"])[()]
