"""File helpers (private): atomic writes (beside the target, then renamed over it), JSON, and the
:class:`~redres.FileAccessError` of a path that cannot be read or written."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np

from .exceptions import FileAccessError


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], object]) -> Path:
    """Call ``write(f)`` on a temporary file beside ``path`` and rename it over ``path``.

    An interruption at any point leaves the previous file (if any) intact and no temporary file.
    The file gets the user's normal permissions (those of the file it replaces, else 0666 less
    the umask), not the 0600 of a temporary file.

    Raises:
        FileAccessError: ``path`` is a folder, its folder is missing or not writable, or the write
            failed (a full disk): the message names ``path``, and no temporary file is left.
    """
    path = Path(path)
    if path.is_dir():
        raise access_error(path, IsADirectoryError(), "write")
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as e:
        raise access_error(path, e, "write") from e
    try:
        os.chmod(tmp, _mode(path))
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as e:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(e, OSError) and not isinstance(e, FileAccessError):
            raise access_error(path, e, "write") from e
        raise
    return path


def access_error(path: str | os.PathLike, error: OSError, verb: str = "read") -> FileAccessError:
    """The FileAccessError of an OSError met reading or writing ``path``, naming ``path`` (never the
    temporary file the error may name) and the reason in words."""
    path = Path(path)
    where = f"cannot {verb} {str(path)!r}"
    if isinstance(error, IsADirectoryError) or path.is_dir():
        return FileAccessError(f"{where}: it is a folder, not a file")
    folder = path.parent
    if not folder.exists():
        return FileAccessError(f"{where}: the folder {str(folder)!r} does not exist (create it first)")
    if not folder.is_dir() or isinstance(error, NotADirectoryError):
        return FileAccessError(f"{where}: {str(folder)!r} is not a folder")
    if isinstance(error, FileNotFoundError):
        return FileAccessError(f"{where}: no such file")
    if isinstance(error, PermissionError):
        what = "create files in" if verb == "write" else "read"
        target = folder if verb == "write" else path
        return FileAccessError(f"{where}: no permission to {what} {str(target)!r}")
    return FileAccessError(f"{where}: {error.strerror or error}")


def _mode(path: Path) -> int:
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def write_json(path: str | os.PathLike, data) -> Path:
    """Write ``data`` as indented JSON (through :func:`jsonable`), atomically."""
    return atomic_write(path, lambda f: f.write(json.dumps(jsonable(data), indent=2).encode()))


def jsonable(obj):
    """Keep what JSON can hold (numbers, strings, lists, dicts); arrays become lists, the rest repr."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.floating | np.integer | np.bool_):
        return obj.item()
    if obj is None or isinstance(obj, str | int | float | bool):
        return obj
    return repr(obj)
