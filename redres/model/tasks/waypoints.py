"""Waypoints from delimited text files (CSV, semicolons, tabs or spaces), for ``PathTask.from_csv``.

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

from ...exceptions import FileFormatError, InvalidProblemError

__all__ = ["COLUMNS", "read_columns"]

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
