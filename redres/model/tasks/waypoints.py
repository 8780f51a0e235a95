"""Waypoints for :class:`~redres.PathTask`: read from delimited text files (CSV, semicolons, tabs or
spaces; ``PathTask.from_csv``), and checked as given (:func:`checked_waypoints`: shapes, sizes,
times, orientations, the return point of a closed path).

The file is read as UTF-8 (a byte-order mark is dropped). Blank lines and lines starting with
``#`` are skipped. The cell separator is detected from the first 20 remaining lines unless given:
tabs, semicolons, then commas, the first that splits every one of those lines into two cells or
more, else runs of spaces and tabs. Empty cells at the end of a line (a
trailing separator) are dropped. Quoted cells follow :mod:`csv` for one-character separators.
"""

from __future__ import annotations

import csv
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ... import _checks
from ...exceptions import FileFormatError, InvalidProblemError
from .rotations import orientations_to_quaternions

__all__ = ["COLUMNS", "MAX_WAYPOINTS", "check_size", "checked_waypoints", "knot_times", "read_columns"]

#: The most waypoints a path takes (see :func:`check_size` for what more would cost).
MAX_WAYPOINTS = 200_000
#: Per waypoint of a loop timed by arc length: seconds and bytes to build the path, seconds to
#: build a Problem's model on it (measured at K = 10⁵ and 10⁶; for the message of a refusal).
_BUILD_SECONDS, _BUILD_BYTES, _MODEL_SECONDS = 40e-6, 1000.0, 0.17e-3

#: The column names a waypoint file may use.
COLUMNS = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")
_QUATERNION = ("qw", "qx", "qy", "qz")
_NAMES = {"\t": "tabs", ";": "semicolons", ",": "commas", "whitespace": "spaces"}
_SNIFF_LINES = 20


def _split(lines: list[str], delimiter: str) -> list[list[str]]:
    """The cells of each line, trailing empty cells dropped."""
    rows = (
        [line.split() for line in lines]
        if delimiter == "whitespace"
        else list(csv.reader(lines, delimiter=delimiter))
    )
    for r in rows:
        while r and not r[-1].strip():
            r.pop()
    return rows


def _detect(p: Path, lines: list[str]) -> str:
    sample = lines[:_SNIFF_LINES]
    for d in ("\t", ";", ",", "whitespace"):
        if min(len(r) for r in _split(sample, d)) >= 2:
            return d
    raise FileFormatError(
        f"{p}: cannot tell how the cells are separated (none of tabs, semicolons, commas and spaces "
        "splits each of the first lines into two cells or more); pass delimiter="
    )


def _read_lines(p: Path) -> list[tuple[int, str]]:
    try:
        text = p.read_text(encoding="utf-8-sig")
    except FileNotFoundError as e:
        raise FileFormatError(f"no such file: {p}") from e
    except IsADirectoryError as e:
        raise FileFormatError(f"{p} is a folder, not a waypoint file") from e
    except (OSError, UnicodeDecodeError) as e:
        raise FileFormatError(f"cannot read {p} as text: {e}") from e
    return [
        (i + 1, s) for i, s in enumerate(text.splitlines()) if s.strip() and not s.lstrip().startswith("#")
    ]


def _names(p: Path, header, columns, width: int, how: str) -> list[str]:
    names = [str(c).strip().lower() for c in columns] if columns is not None else header
    if names is None:
        if width not in (2, 3):
            raise FileFormatError(
                f"{p}: {width} columns and no header (cells split at {how}); add a header row naming "
                f"them ({', '.join(COLUMNS)}) or pass columns= (or delimiter=)"
            )
        names = ["x", "y", "z"][:width]
    unknown = [c for c in names if c not in COLUMNS]
    if unknown:
        raise FileFormatError(
            f"{p}: unknown column {unknown[0]!r} (cells split at {how}; pass delimiter= if that is "
            f"wrong); columns are named from: {', '.join(COLUMNS)}"
        )
    if len(set(names)) != len(names):
        raise FileFormatError(f"{p}: a column name appears twice in {names}")
    if "x" not in names or "y" not in names:
        raise FileFormatError(f"{p}: columns x and y are required, got {names}")
    qn = [c for c in _QUATERNION if c in names]
    if qn and len(qn) != 4:
        raise FileFormatError(f"{p}: quaternion columns must be all of qw, qx, qy, qz, got {qn}")
    return names


def _numbers(p: Path, rows, lines, names, how: str) -> np.ndarray:
    for line, cells in zip(lines, rows, strict=True):
        if len(cells) != len(names):
            raise FileFormatError(
                f"{p}, line {line}: {len(cells)} cells, expected {len(names)} ({', '.join(names)}); "
                f"cells are split at {how} (pass delimiter= to change that)"
            )
    try:
        data = np.array(rows, dtype=float)
    except ValueError:
        data = np.array([[_number(c) for c in cells] for cells in rows])
    bad = np.argwhere(~np.isfinite(data))
    if bad.size:
        r, c = bad[0]
        raise FileFormatError(
            f"{p}, line {lines[r]}, column {names[c]!r}: {rows[r][c].strip()!r} is not a finite number"
        )
    return data


def _number(cell: str) -> float:
    try:
        return float(cell)
    except ValueError:
        return np.nan


def read_columns(
    path: str | os.PathLike,
    columns: Sequence[str] | None = None,
    delimiter: str | None = None,
    check_rows: Callable[[int], None] | None = None,
) -> tuple[Path, dict[str, np.ndarray]]:
    """The named columns of a waypoint file.

    Args:
        path: The file.
        columns: The names of its columns in order (for a file without a header, or to override
            it), from :data:`COLUMNS`; default the header row, else x, y (2 columns) or x, y, z.
        delimiter: None (detect), ``"whitespace"`` (runs of spaces and tabs) or one character.
        check_rows: Called with the number of data rows before they are split into cells (it
            may raise).

    Returns:
        The path, and each column's values by name, shape (rows,).

    Raises:
        InvalidProblemError: A delimiter that is not None, "whitespace" or one character.
        FileFormatError: A missing or unreadable file, no data rows, separators that cannot be
            told apart, unknown, repeated or missing column names (x and y are required; qw, qx,
            qy, qz all or none), a row with the wrong number of cells, a cell that is not a finite
            number.
    """
    if (
        delimiter is not None
        and delimiter != "whitespace"
        and (not isinstance(delimiter, str) or len(delimiter) != 1 or delimiter in "\r\n\"'")
    ):
        raise InvalidProblemError(
            f"delimiter must be None (detect it), 'whitespace' or one character (not a quote or a "
            f"line break), got {delimiter!r}"
        )
    p = Path(path)
    numbered = _read_lines(p)
    if not numbered:
        raise FileFormatError(f"{p} has no data rows")
    lines = [s for _, s in numbered]
    d = _detect(p, lines) if delimiter is None else delimiter
    how = _NAMES.get(d, repr(d))
    try:
        first = _split(lines[:1], d)[0]
        header = None
        try:
            [float(c) for c in first]
        except ValueError:
            header = [c.strip().lower() for c in first]
            lines, numbered = lines[1:], numbered[1:]
        if check_rows is not None and lines:
            check_rows(len(lines))
        rows = _split(lines, d)
    except csv.Error as e:
        raise FileFormatError(f"cannot read {p} as CSV: {e}") from e
    names = _names(p, header, columns, len(rows[0]) if rows else len(header or ()), how)
    if not rows:
        raise FileFormatError(f"{p} has a header but no data rows")
    data = _numbers(p, rows, [n for n, _ in numbered], names, how)
    return p, {c: data[:, i] for i, c in enumerate(names)}


# -- waypoints as given: checked ------------------------------------------------------
def check_size(K: int) -> None:
    """Refuse more than :data:`MAX_WAYPOINTS` waypoints, with what they would cost."""
    if K > MAX_WAYPOINTS:
        raise InvalidProblemError(
            f"{K} waypoints are more than a path takes (at most {MAX_WAYPOINTS}): building the path "
            f"would take about {K * _BUILD_SECONDS:.0f} s and {K * _BUILD_BYTES / 1e9:.1f} GB, and a "
            f"Problem's model on it about {K * _MODEL_SECONDS / 60:.0f} min more; thin the data out "
            "(detail finer than the control grid is lost on it anyway, see PathTask.check_grid)"
        )


def knot_times(tv: np.ndarray, K: int, period, closed: bool) -> tuple[float, np.ndarray]:
    """The duration and the K + 1 (closed) or K (open) knot times of given waypoint times."""
    sizes = (K, K + 1) if closed else (K,)
    if tv.size not in sizes:
        allowed = " or ".join(str(s) for s in sizes)
        raise InvalidProblemError(f"times must have {allowed} entries for {K} waypoints, got {tv.size}")
    if np.any(np.diff(tv) <= 0):
        i = int(np.flatnonzero(np.diff(tv) <= 0)[0])
        raise InvalidProblemError(
            f"times must be strictly increasing; times[{i}] = {tv[i]} >= times[{i + 1}] = {tv[i + 1]}"
        )
    if closed and tv.size == K:
        if period is None:
            raise InvalidProblemError(
                "a closed path with one time per waypoint needs period (or the return time as "
                "an extra entry of times)"
            )
        T = _checks.scalar("period", period, minimum=0, strict=True)
        if tv[0] + T <= tv[-1]:
            raise InvalidProblemError(
                f"period {T} is too short: the last waypoint is at {tv[-1] - tv[0]} s after the first"
            )
        tv = np.append(tv, tv[0] + T)
    T = float(tv[-1] - tv[0])
    if period is not None:
        given = _checks.scalar("period", period, minimum=0, strict=True)
        if abs(given - T) > 1e-12 * max(1.0, abs(T)):
            what = "loop time" if closed else "duration"
            raise InvalidProblemError(f"period {given} disagrees with the {what} {T} that times give")
    return T, tv


def checked_waypoints(points, period, closed: bool, times, orientations):
    """The waypoints of :class:`~redres.PathTask` checked: ``(P, T, knot times or None,
    quaternions or None)``, the return point of a closed path dropped.

    Raises:
        InvalidProblemError: Wrong shapes, NaN, more than :data:`MAX_WAYPOINTS`, equal
            consecutive waypoints, times that do not increase or disagree with ``period``.
    """
    try:
        P = np.array(points, dtype=float)
    except (TypeError, ValueError) as e:
        raise InvalidProblemError(f"points must be an array of numbers, shape (K, 2) or (K, 3): {e}") from e
    if P.ndim != 2 or P.shape[1] not in (2, 3):
        raise InvalidProblemError(
            f"points must have shape (K, 2) or (K, 3), one waypoint per row; got shape {P.shape}"
        )
    check_size(P.shape[0])
    if not np.all(np.isfinite(P)):
        row = int(_checks.nonfinite_rows(P)[0])
        raise InvalidProblemError(f"points must be finite; row {row} is {P[row].tolist()}")
    if orientations is not None and P.shape[1] != 3:
        raise InvalidProblemError("orientations need 3-D waypoints, shape (K, 3)")
    quats = None if orientations is None else orientations_to_quaternions(orientations, P.shape[0])
    tv = None
    if times is not None:
        try:
            tv = np.array(times, dtype=float).reshape(-1) if np.ndim(times) == 1 else None
        except (TypeError, ValueError) as e:
            raise InvalidProblemError(f"times must be a vector of numbers: {e}") from e
        if tv is None:
            raise InvalidProblemError(f"times must be a vector, got shape {np.shape(times)}")
        if not np.all(np.isfinite(tv)):
            raise InvalidProblemError(f"times must be finite, got {tv.tolist()}")
    scale = max(1.0, float(np.abs(P).max())) if P.size else 1.0
    if closed and P.shape[0] >= 2 and np.abs(P[-1] - P[0]).max() <= 1e-12 * scale:
        if tv is not None and tv.size == P.shape[0] + 1:
            raise InvalidProblemError(
                "the last waypoint repeats the first (the return point), so times may have one "
                f"entry per waypoint ({P.shape[0]}) but not {tv.size}"
            )
        if quats is not None and abs(abs(quats[-1] @ quats[0]) - 1) > 1e-9:
            raise InvalidProblemError(
                "the last waypoint repeats the first (the return point) but its orientation differs"
            )
        P = P[:-1]
        quats = None if quats is None else quats[:-1]
    K, kmin = P.shape[0], 3 if closed else 2
    if K < kmin:
        kind = "closed" if closed else "open"
        raise InvalidProblemError(f"a {kind} path needs at least {kmin} distinct waypoints, got {K}")
    Y = np.vstack([P, P[:1]]) if closed else P
    gaps = np.linalg.norm(np.diff(Y, axis=0), axis=1)
    if np.any(gaps <= 1e-12 * scale):
        i = int(np.flatnonzero(gaps <= 1e-12 * scale)[0])
        j = (i + 1) % K
        raise InvalidProblemError(
            f"waypoints {i} and {j} are equal ({P[i].tolist()}): consecutive waypoints must differ"
        )
    if tv is None:
        if period is None:
            what = "the time of one loop" if closed else "the duration of the path"
            raise InvalidProblemError(f"period ({what}) is required when times are not given")
        T = _checks.scalar("period", period, minimum=0, strict=True)
        return P, T, None, quats
    T, tv = knot_times(tv, K, period, closed)
    return P, T, tv, quats
