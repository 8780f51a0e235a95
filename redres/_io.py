"""File helpers (private): atomic writes (beside the target, then renamed over it), JSON, and the
:class:`~redres.FileAccessError` of a path that cannot be read or written."""

from __future__ import annotations

import json
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO

import numpy as np

from .exceptions import FileAccessError, FileFormatError


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], object]) -> Path:
    """Call ``write(f)`` on a temporary file beside ``path`` and rename it over ``path``.

    An interruption at any point leaves the previous file (if any) intact and no temporary file.
    The file gets the user's normal permissions (those of the file it replaces, else 0666 less
    the umask), not the 0600 of a temporary file.

    Only a regular file is ever replaced: the rename would turn a symbolic link into a file (its
    target left as it was), feed a FIFO's reader nothing and replace a device node, so those are
    refused by name (:func:`check_write_target`), as is a file of another user's.

    Raises:
        FileAccessError: ``path`` is a folder, a symbolic link, a FIFO, a device or a socket, or
            another user's file; its folder is missing or not writable; or the write failed (a
            full disk): the message names ``path``, and no temporary file is left.
    """
    path = Path(path)
    check_write_target(path)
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


_KINDS = (
    (stat.S_ISLNK, "a symbolic link"),
    (stat.S_ISDIR, "a folder, not a file"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def check_write_target(path: str | os.PathLike, verb: str = "write") -> None:
    """Refuse, before anything is written, a ``path`` that is there but is not a regular file of
    this user's (a symbolic link, a folder, a FIFO, a device, a socket, another user's file).

    Raises:
        FileAccessError: Naming the path and what it is.
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as e:
        raise access_error(path, e, verb) from e
    for test, kind in _KINDS:
        if test(st.st_mode):
            extra = f" (to {os.readlink(path)!r})" if kind == "a symbolic link" else ""
            raise FileAccessError(
                f"cannot {verb} {str(path)!r}: it is {kind}{extra}; redres writes only regular files "
                "(write to another path, or to the file itself)"
            )
    if hasattr(os, "geteuid") and st.st_uid != os.geteuid():
        raise FileAccessError(
            f"cannot {verb} {str(path)!r}: it belongs to another user (uid {st.st_uid}); "
            "write to a path of your own"
        )


def open_append(path: str | os.PathLike, verb: str = "write"):
    """``path`` opened for appending text, created 0666 less the umask when missing: only a regular
    file of this user's (:func:`check_write_target`; a symbolic link is not followed).

    Raises:
        FileAccessError: As :func:`check_write_target`, or the file cannot be opened.
    """
    path = Path(path)
    check_write_target(path, verb)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
    except OSError as e:
        raise access_error(path, e, verb) from e
    return os.fdopen(fd, "a")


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
        if verb.split()[0] != "write":
            what, target = "read", path
        elif os.path.lexists(path):
            what, target = "write", path
        else:
            what, target = "create files in", folder
        return FileAccessError(
            f"{where}: no permission to {what} {str(target)!r} (its permissions, or it is immutable); "
            "choose a path you may write"
            if what != "read"
            else f"{where}: no permission to read {str(target)!r}"
        )
    return FileAccessError(f"{where}: {error.strerror or error}")


def path_component(name: object, what: str) -> str:
    """``name`` if it is one plain path component (a file name that stays in its folder).

    Refused: a non-string, the empty string, ``.`` and ``..``, and any name holding a path
    separator (``/``, ``\\``), a NUL or another control character.

    Args:
        name: The name that becomes a file name.
        what: What it is, for the message (``"the kernel package's key"``).

    Raises:
        FileFormatError: Naming ``what`` and the name.
    """
    if (
        not isinstance(name, str)
        or name in ("", ".", "..")
        or any(sep in name for sep in ("/", "\\", os.sep, os.altsep or "/"))
        or any(ord(ch) < 32 or ord(ch) == 127 for ch in name)
    ):
        raise FileFormatError(
            f"{what} {name!r} is not a plain file name (one path component, no '/', '\\', '..' or "
            "control characters): it would name a file outside its folder"
        )
    return name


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
