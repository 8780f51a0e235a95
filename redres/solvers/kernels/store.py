r"""The on-disk cache of compiled kernels: its folder, who may have written it, and its entries.

**Where.** ``$REDRES_CACHE``, else ``$XDG_CACHE_HOME/redres``, else ``~/.cache/redres``. The
folder is created with mode 0700.

**Whose.** Loading a shared library runs its code (its constructors run before any check of its
values), so a sha256 written beside it proves nothing about who wrote it. As ssh does with its
keys, a cache folder or entry file that is not owned by the current user, or that group or others
may write, is not used: it is ignored with a one-line note, and nothing is compiled into such a
folder (the direct method then runs interpreted). Every file of an entry is written with mode
0600; no pickle is ever read from the cache.

**An entry** of one problem is ``<key>.json`` (what the key was made of, the sha256 and name of
each file, the kernels' sparsity patterns and a reference point, the model's fields, the compiler
and the compile time) beside ``<key>-<sha256[:12]>.so`` (the compiled kernels) and
``<key>-<sha256[:12]>.model`` (the model's CasADi Functions, serialized, each with its own
sha256). Files are written to a temporary name and moved into place with ``os.replace`` (a
loaded library is mapped into memory and is never written into), the metadata last.

**The key** hashes the problem's :meth:`~redres.Problem.fingerprint` (θ(t₀) is not in it: one
entry serves every start pose and every stage-2 worker), the source of the code that builds the
model and its kernels (:func:`source_hash`: an entry made by other code is never used), the
Function options, :data:`ENTRY_FORMAT`, the compiler flags and CasADi's version. Computing it
builds nothing symbolic.
"""

from __future__ import annotations

import hashlib
import json
import os
import stat
import sys
import tempfile
import threading
import warnings
import weakref
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

from ..._io import path_component
from ...exceptions import FileFormatError, InvalidOptionError
from ...model.symbolic.model import FUNCTION_OPTIONS

if TYPE_CHECKING:
    from ...model.problem import Problem

__all__ = [
    "ENTRY_FORMAT",
    "SUFFIXES",
    "THREADS_FROM_INTERVALS",
    "Entry",
    "cache_dir",
    "check_key",
    "entry_key",
    "entry_path",
    "entry_signature",
    "events",
    "key_material",
    "note",
    "read_entry",
    "read_file",
    "record",
    "remove_entry",
    "resolve_mode",
    "resolve_threads",
    "sha256_hex",
    "source_hash",
    "trusted_dir",
    "untrusted_reason",
    "write_entry",
    "write_private",
]

#: The layout of an entry and of its kernels (inputs, outputs, files); part of every key.
ENTRY_FORMAT = "5"

_noted: set[str] = set()
_lock = threading.Lock()
_fingerprints: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # Problem -> its fingerprint
_parsed: dict[tuple, dict] = {}  # the metadata read so far, per path and state of the file
_events: dict[str, list[str]] = {}  # what happened to each entry in this process, by key


class Entry(NamedTuple):
    """A cache entry whose metadata match the key and whose files pass the ownership rules.

    Attributes:
        key: The entry's key.
        meta: Its metadata (the parsed ``<key>.json``).
        meta_path: ``<key>.json``.
        signature: (mtime [ns], size) of ``<key>.json`` when it was read.
    """

    key: str
    meta: dict
    meta_path: Path
    signature: tuple[int, int]

    def file(self, kind: str) -> Path:
        """The path of the entry's file ``kind`` (``"so"`` or ``"model"``), as named in its metadata.

        Raises:
            ValueError: The metadata name no such file, or a name outside the folder.
        """
        name = str(self.meta.get("files", {}).get(kind, {}).get("name", ""))
        if not name or Path(name).name != name or not name.startswith(self.key):
            raise ValueError(f"corrupted: file name {name!r} of {kind!r}")
        return self.meta_path.parent / name


def note(key: str, message: str) -> None:
    """A one-line note (UserWarning), once per process and key."""
    with _lock:
        if key in _noted:
            return
        _noted.add(key)
    warnings.warn(message, UserWarning, stacklevel=4)


def record(key: str, text: str) -> None:
    """Record a one-line event of an entry in this process (loaded, discarded, received, compiled)."""
    with _lock:
        seen = _events.setdefault(key, [])
        if text not in seen:
            seen.append(text)


def events(key: str) -> list[str]:
    """The events of an entry in this process, in order (see :func:`record`)."""
    with _lock:
        return list(_events.get(key, ()))


def cache_dir() -> Path:
    """The cache directory: ``$REDRES_CACHE``, else ``$XDG_CACHE_HOME/redres``, else ``~/.cache/redres``."""
    root = os.environ.get("REDRES_CACHE")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "redres")
    return Path(root).expanduser()


def untrusted_reason(path: Path) -> str | None:
    """Why ``path`` must not be trusted (another owner, writable by group or others, not a regular
    file or folder), or None. Where the OS has no owners (Windows) nothing is refused."""
    if not hasattr(os, "geteuid"):
        return None
    st = os.stat(path)
    if not (stat.S_ISDIR(st.st_mode) or stat.S_ISREG(st.st_mode)):
        return "not a regular file or folder"
    if st.st_uid != os.geteuid():
        return f"owned by uid {st.st_uid}, not by this user (uid {os.geteuid()})"
    if st.st_mode & 0o022:
        return f"writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def trusted_dir(create: bool = False) -> Path | None:
    """The cache directory if this user may trust it (created with mode 0700 when ``create``), else
    None with a one-line note: a folder another user owns or may write is never read or written."""
    d = cache_dir()
    try:
        if create and not d.exists():
            d.mkdir(parents=True, mode=0o700, exist_ok=True)
            os.chmod(d, 0o700)
        if not d.exists():
            return None
        reason = untrusted_reason(d)
    except OSError as e:
        note(
            f"cache-{d}", f"redres: cannot use the kernel cache {d} ({e}): the direct method runs interpreted"
        )
        return None
    if reason is not None:
        note(
            f"untrusted-{d}",
            f"redres: the kernel cache {d} is {reason}: not used (its libraries could run another user's "
            f"code); the direct method runs interpreted (chmod 700 {d}, or set $REDRES_CACHE to a folder "
            "of your own)",
        )
        return None
    return d


def resolve_mode(compiled: bool | None) -> bool | None:
    """``compiled`` if given, else ``$REDRES_COMPILED`` (``auto`` or unset: None; ``1``/``0``, ...)."""
    if compiled is not None:
        if not isinstance(compiled, (bool, np.bool_)):
            raise InvalidOptionError(f"compiled must be None, True or False, got {compiled!r}")
        return bool(compiled)
    env = os.environ.get("REDRES_COMPILED", "").strip().lower()
    if env in ("", "auto", "none"):
        return None
    if env in ("1", "true", "yes", "on"):
        return True
    if env in ("0", "false", "no", "off"):
        return False
    raise InvalidOptionError(f"$REDRES_COMPILED must be auto, 1 or 0 (or true / false), got {env!r}")


#: Fewest intervals for which the main thread evaluates the kernels on several threads.
THREADS_FROM_INTERVALS = 40


def resolve_threads(threads: int | None, intervals: int | None = None, coarse: bool = False) -> int:
    """Threads that evaluate the step (its kernels, or the interpreted one) inside an IPOPT iteration.

    ``threads`` if given (>= 1), else ``$REDRES_THREADS``, else 1 in a worker (a thread other
    than the main one, or a child process: stage 2 parallelizes over solves there), and in the
    main thread for at least :data:`THREADS_FROM_INTERVALS` intervals (1 for fewer) the cores
    this process may use (at most 8): with ``coarse`` all of them (the interpreted step, a
    millisecond or more per interval: a second thread paid 1.5x with one core busy, 33.5 s -> 22.7 s
    on the closed square), else those the machine's load leaves idle (the compiled kernels, a few
    microseconds per interval: a second thread pays on an idle core and costs on a busy one).
    """
    if threads is None:
        env = os.environ.get("REDRES_THREADS", "").strip()
        if env:
            try:
                threads = int(env)
            except ValueError:
                raise InvalidOptionError(f"$REDRES_THREADS must be an integer >= 1, got {env!r}") from None
        elif threading.current_thread() is not threading.main_thread() or _child_process():
            return 1
        elif intervals is not None and intervals < THREADS_FROM_INTERVALS:
            return 1
        else:
            cores = len(
                os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else range(os.cpu_count() or 1)
            )
            try:
                idle = cores if coarse else cores - os.getloadavg()[0]
            except OSError:  # no load average (Windows)
                idle = cores
            return max(1, min(cores, int(idle + 0.5), 8))
    if isinstance(threads, (bool, np.bool_)) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise InvalidOptionError(f"threads (or $REDRES_THREADS) must be an integer >= 1, got {threads!r}")
    return int(threads)


def _child_process() -> bool:
    """Whether this process is a multiprocessing child (one that never imported multiprocessing is
    not: a child imports it before it runs anything, so ``import redres`` need not)."""
    mp = sys.modules.get("multiprocessing")
    return mp is not None and mp.parent_process() is not None


@lru_cache(maxsize=1)
def source_hash() -> str:
    """The sha256 (16 hex digits) of the code that builds a model and its kernels: every module of
    :mod:`redres.model` (its subpackages too) and :mod:`redres.solvers.kernels.build` (about a
    millisecond, once)."""
    here = Path(__file__).resolve().parent
    model = here.parents[1] / "model"
    files = [(f.relative_to(model).as_posix(), f) for f in sorted(model.rglob("*.py"))]
    files.append(("build.py", here / "build.py"))
    h = hashlib.sha256()
    for name, f in files:
        h.update(name.encode() + b"\x00" + f.read_bytes() + b"\x00")
    return h.hexdigest()[:16]


def key_material(problem: Problem, flags: tuple) -> dict:
    """What the key of a problem's entry is made of (nothing symbolic is built)."""
    with _lock:
        fingerprint = _fingerprints.get(problem)
    if fingerprint is None:  # a Problem is immutable: once per problem
        fingerprint = problem.fingerprint()
        with _lock:
            _fingerprints[problem] = fingerprint
    return {
        "fingerprint": fingerprint,
        "source": source_hash(),
        "function_options": repr(sorted(FUNCTION_OPTIONS.items())),
        "format": ENTRY_FORMAT,
        "flags": list(flags),
        "casadi": ca.__version__,  # type: ignore[attr-defined]  # absent from casadi's stubs
    }


def entry_key(material: dict) -> str:
    """The key (32 hex digits) of an entry made of ``material``."""
    return hashlib.sha256(json.dumps(material, sort_keys=True).encode()).hexdigest()[:32]


#: The suffix of each kind of an entry's files.
SUFFIXES = {"so": ".so", "model": ".model"}


def check_key(key: object) -> str:
    """``key`` if it is an entry key (32 lowercase hex digits, as :func:`entry_key` makes): the
    only names an entry's files are made of, so that none names a file outside the cache folder.

    Raises:
        FileFormatError: Naming the key.
    """
    path_component(key, "the cache entry's key")
    if not isinstance(key, str) or len(key) != 32 or key.strip("0123456789abcdef"):
        raise FileFormatError(f"the cache entry's key {key!r} is not 32 lowercase hex digits")
    return key


def entry_path(problem: Problem, flags: tuple) -> Path:
    """The metadata file of the problem's cache entry (it may not exist)."""
    return cache_dir() / f"{entry_key(key_material(problem, flags))}.json"


def entry_signature(problem: Problem, flags: tuple) -> tuple[int, int] | None:
    """(mtime [ns], size) of the problem's cache entry, None without one: a memo of a build
    that used (or failed to use) an entry is not reused once the entry was replaced."""
    try:
        st = entry_path(problem, flags).stat()
    except OSError:
        return None
    return (st.st_mtime_ns, st.st_size)


def read_entry(problem: Problem, flags: tuple) -> Entry | None:
    """The problem's entry (its metadata read and checked, nothing loaded), or None without one.

    An entry whose metadata or files another user owns or may write is ignored with a one-line
    note (None).

    Raises:
        ValueError: The entry is stale (its key material differs) or its metadata are corrupted.
    """
    material = key_material(problem, flags)
    key = entry_key(material)
    d = trusted_dir()
    if d is None:
        return None
    meta_path = d / f"{key}.json"
    try:
        st = meta_path.stat()
    except OSError:
        return None
    reason = untrusted_reason(meta_path)
    if reason is not None:
        note(f"untrusted-{meta_path}", f"redres: ignored the cached kernels {meta_path} ({reason})")
        return None
    state = (str(meta_path), st.st_ino, st.st_mtime_ns, st.st_size)
    meta = _parsed.get(state)
    if meta is None:
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, ValueError) as e:
            raise ValueError(f"corrupted: {e}") from e
        _parsed[state] = meta
    if not isinstance(meta, dict) or meta.get("material") != material:
        raise ValueError("stale: its key material differs")
    entry = Entry(key, meta, meta_path, (st.st_mtime_ns, st.st_size))
    for kind in meta.get("files", {}):
        path = entry.file(kind)
        reason = untrusted_reason(path) if path.exists() else None
        if reason is not None:
            note(f"untrusted-{path}", f"redres: ignored the cached kernels {path} ({reason})")
            return None
    return entry


def sha256_hex(data: bytes) -> str:
    """The sha256 of ``data``, hex."""
    return hashlib.sha256(data).hexdigest()


def read_file(entry: Entry, kind: str) -> bytes:
    """The bytes of an entry's file, checked against the sha256 of its metadata (before any use).

    Raises:
        ValueError: The file is missing or its sha256 differs.
    """
    path = entry.file(kind)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise ValueError(f"corrupted: {path.name} cannot be read ({e.strerror})") from e
    if sha256_hex(data) != entry.meta["files"][kind].get("sha256"):
        raise ValueError(f"corrupted: the sha256 of {path.name} differs")
    return data


def remove_entry(entry_or_path: Entry | Path) -> None:
    """Delete an entry's metadata and files (a read-only cache or a file gone already: no error)."""
    if isinstance(entry_or_path, Entry):
        paths = [entry_or_path.meta_path]
        for kind in entry_or_path.meta.get("files", {}):
            try:
                paths.append(entry_or_path.file(kind))
            except ValueError:
                continue
    else:
        paths = [entry_or_path]
    for p in paths:
        try:
            p.unlink()
        except OSError:
            pass


def write_private(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (a temporary file of mode 0600 moved into place)."""
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise


def write_entry(folder: Path, key: str, meta: dict, files: dict[str, tuple[str, Path | bytes]]) -> Path:
    """Write an entry: each file (``kind -> (suffix, staged path or bytes)``) under its sha256 name,
    then the metadata; earlier files of the key are removed (a process may still map them).

    Returns:
        The metadata path.

    Raises:
        FileFormatError: ``key`` is not an entry key (:func:`check_key`) or a suffix is not one
            of :data:`SUFFIXES` (nothing is written).
    """
    check_key(key)
    for kind, (suffix, _) in files.items():
        if SUFFIXES.get(kind) != suffix:
            raise FileFormatError(f"an entry's {kind!r} file must end {SUFFIXES.get(kind)!r}, not {suffix!r}")
    meta = dict(meta, files={})
    keep = set()
    for kind, (suffix, src) in files.items():
        data = src.read_bytes() if isinstance(src, Path) else src
        sha = hashlib.sha256(data).hexdigest()
        target = folder / f"{key}-{sha[:12]}{suffix}"
        if isinstance(src, Path):
            os.chmod(src, 0o600)
            os.replace(src, target)  # atomic; a library is never written into once it has a name
        else:
            write_private(target, data)
        meta["files"][kind] = {"name": target.name, "sha256": sha}
        keep.add(target)
    meta_path = folder / f"{key}.json"
    write_private(meta_path, json.dumps(meta, indent=1).encode())
    for old in folder.glob(f"{key}-*"):
        if old not in keep:
            remove_entry(old)
    return meta_path
