"""Validation helpers shared by the public constructors (private)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np

from .exceptions import ImmutableError, InvalidOptionError, InvalidProblemError, RedresError


class _SealedType(type):
    """Seals each instance once its constructor (the outermost ``__init__``) has returned."""

    def __call__(cls, *args, **kwargs):
        obj = super().__call__(*args, **kwargs)
        obj.__dict__["_sealed"] = True
        return obj


class Sealed(metaclass=_SealedType):
    """A record whose public attributes are fixed once it is made.

    Assigning or deleting a public attribute (a name without a leading underscore) after the
    constructor returned raises :class:`~redres.ImmutableError`: a Problem made from the object
    has derived its model from it already, so the change would be silently ignored. Private
    caches (``_name``) stay writable.
    """

    def __setattr__(self, name: str, value) -> None:
        self._check_sealed(name)
        object.__setattr__(self, name, value)

    def __delattr__(self, name: str) -> None:
        self._check_sealed(name)
        object.__delattr__(self, name)

    def _check_sealed(self, name: str) -> None:
        if not name.startswith("_") and self.__dict__.get("_sealed"):
            kind = type(self).__name__
            raise ImmutableError(
                f"a {kind} cannot be changed once made ({kind}.{name}): a Problem built from it keeps "
                f"the value it was made with; make a new {kind} (and a new Problem, e.g. "
                "problem.replace(task=..., robot=...))"
            )


def frozen(a: np.ndarray) -> np.ndarray:
    """Return ``a`` marked read-only, so that an immutable record stays immutable."""
    a.flags.writeable = False
    return a


def vector(name: str, value, size: int | None = None, *, infinite: bool = False) -> np.ndarray:
    """A finite float vector of the given size, read-only.

    With ``infinite`` the entries may also be -inf or +inf (never NaN).
    """
    try:
        a = np.array(value, dtype=float).reshape(-1) if np.ndim(value) <= 1 else None
    except (TypeError, ValueError) as e:
        raise InvalidProblemError(f"{name} must be a vector of numbers, got {value!r}") from e
    if a is None:
        raise InvalidProblemError(f"{name} must be a vector, got shape {np.shape(value)}")
    if size is not None and a.size != size:
        raise InvalidProblemError(f"{name} must have length {size}, got {a.size}")
    if np.any(np.isnan(a)) if infinite else not np.all(np.isfinite(a)):
        what = "numbers or ±inf (not NaN)" if infinite else "finite"
        raise InvalidProblemError(f"{name} must be {what}, got {a.tolist()}")
    return frozen(a)


def direction(name: str, value, size: int | None = None) -> tuple[np.ndarray, float, float]:
    """A nonzero finite vector as ``(unit, largest, rest)``: its direction (unit length, read-only),
    its largest absolute entry and the length of ``value / largest``, so that its length is
    ``largest · rest`` without overflow or underflow (a normal of (1e300, 1e300) or
    (1e-200, 1e-200) is a direction like any other).

    Raises:
        InvalidProblemError: Not a finite vector of ``size``, or all zeros.
    """
    a = vector(name, value, size)
    largest = float(np.max(np.abs(a), initial=0.0))
    if largest == 0:
        raise InvalidProblemError(f"{name} must be nonzero (it is a direction), got {a.tolist()}")
    with np.errstate(over="ignore", under="ignore"):
        length = float(np.linalg.norm(a))
    if 1e-150 < length < 1e150:  # as before: a / |a| (the fingerprints of such vectors unchanged)
        return frozen(a / length), 1.0, length
    scaled = a / largest
    rest = float(np.linalg.norm(scaled))
    return frozen(scaled / rest), largest, rest


def broadcast(name: str, value, size: int) -> np.ndarray:
    """``vector(name, value, size)``, with a scalar repeated ``size`` times."""
    return vector(name, np.full(size, value, dtype=float) if np.ndim(value) == 0 else value, size)


def weights(name: str, value, size: int) -> np.ndarray:
    """A nonnegative weight vector: a scalar is broadcast to ``size`` entries."""
    a = broadcast(name, value, size)
    if np.any(a < 0):
        raise InvalidProblemError(f"{name} must be finite and >= 0, got {a.tolist()}")
    return frozen(a)


def scalar(name: str, value, *, minimum: float | None = None, strict: bool = False) -> float:
    """A finite float, optionally bounded below."""
    try:
        x = float(value)
    except (TypeError, ValueError) as e:
        raise InvalidProblemError(f"{name} must be a number, got {value!r}") from e
    if not np.isfinite(x):
        raise InvalidProblemError(f"{name} must be finite, got {x}")
    if minimum is not None and (x <= minimum if strict else x < minimum):
        op = ">" if strict else ">="
        raise InvalidProblemError(f"{name} must be {op} {minimum}, got {x}")
    return x


def bounds(name: str, value, size: int) -> tuple[np.ndarray, np.ndarray] | None:
    """A ``(lower, upper)`` pair of vectors with lower <= upper, or None.

    Each side is a scalar (repeated ``size`` times) or a vector of length ``size``. An entry
    may be infinite: -inf below and +inf above mean "no limit on that side" (a continuous
    joint has both). NaN, a lower limit of +inf and an upper limit of -inf are refused.
    """
    if value is None:
        return None
    if not isinstance(value, Sequence | np.ndarray) or len(value) != 2:
        raise InvalidProblemError(f"{name} must be a (lower, upper) pair, got {value!r}")
    lo, hi = (
        vector(f"{name} {side}", np.full(size, v, dtype=float) if np.ndim(v) == 0 else v, size, infinite=True)
        for side, v in zip(("lower", "upper"), value, strict=True)
    )
    for side, a, wrong in (("lower", lo, np.inf), ("upper", hi, -np.inf)):
        bad = np.flatnonzero(a == wrong)
        if bad.size:
            raise InvalidProblemError(
                f"{name}: {side} limit {wrong} for joint {int(bad[0]) + 1} leaves no room; "
                "use -inf (lower) or +inf (upper) for no limit on that side"
            )
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise InvalidProblemError(
            f"{name}: lower limit above upper limit for joint {i + 1} ({lo[i]} > {hi[i]})"
        )
    return lo, hi


def choice(name: str, value, options: Sequence, error: type[RedresError] = InvalidProblemError):
    """``value`` if it is one of ``options``, else ``error("unknown <name> ...; choose one of: ...")``."""
    if not isinstance(value, str | int) or value not in options:
        raise error(f"unknown {name} {value!r}; choose one of: {', '.join(map(str, options))}")
    return value


def integer(name: str, value, minimum: int = 0, error: type[RedresError] = InvalidProblemError) -> int:
    """``value`` as an int if it is an integer (not a bool) >= ``minimum``, else ``error``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise error(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def positive(name: str, value, error: type[RedresError] = InvalidProblemError) -> float:
    """``value`` as a float if it is finite and > 0, else ``error``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = float("nan")
    if isinstance(value, bool) or not np.isfinite(x) or x <= 0:
        raise error(f"{name} must be finite and > 0, got {value!r}")
    return x


def renamed(where: str, given: dict, names: dict[str, str]) -> dict:
    """Keywords under their current names: each old name in ``names`` ({old: new}) that ``given``
    holds is moved to its new name with a DeprecationWarning.

    Raises:
        InvalidOptionError: A keyword that is neither (naming it), or both names given.
    """
    out = {}
    for key, value in given.items():
        if key not in names:
            raise InvalidOptionError(f"{where} got an unexpected keyword argument {key!r}")
        warnings.warn(f"{where}: {key}= is now {names[key]}=", DeprecationWarning, stacklevel=3)
        out[names[key]] = value
    return out


def nonfinite_rows(values) -> np.ndarray:
    """The indices of the rows of ``values`` (shape (K, ...)) that hold a non-finite number."""
    values = np.asarray(values, dtype=float)
    return np.flatnonzero(~np.all(np.isfinite(values.reshape(len(values), -1)), axis=1))
