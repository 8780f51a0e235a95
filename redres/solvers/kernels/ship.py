"""Compiled kernels that travel: a cache entry packed into bytes and installed in another cache.

A stage-2 search sends the client's entry to its executor's workers (:mod:`redres.drivers.stage2.cluster`):
:func:`package_kernels` packs the entry (its metadata and the bytes of its files: the library and
the stored model, 1–3.5 MB for a 7-dof arm), :func:`install_package` writes it into the worker's
own cache folder (created 0700, the folder's ownership checked as for any entry) after checking
every file's sha256 against the metadata that came with it. Nothing is loaded there: the
worker's first solve loads the entry as any cached one, which checks the values at its reference
points; an entry that cannot be used there (another OS or CPU, another redres or CasADi: another
key) is discarded, and the worker compiles its own in the background or solves interpreted.
What happened is kept as the entry's events (:func:`~redres.solvers.kernels.store.events`), which
a search reports per worker.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from ...exceptions import FileFormatError
from . import cache as kernel_cache
from . import store as kernel_store

if TYPE_CHECKING:
    from ...model.problem import Problem

__all__ = ["KernelPackage", "install_package", "package_kernels"]

_installed: dict[str, str] = {}  # per key, what installing it did in this process
_lock = threading.Lock()


@dataclass(frozen=True)
class KernelPackage:
    """A cache entry as bytes (pickles; a dask worker plugin or a task argument carries it).

    Attributes:
        key: The entry's key.
        meta: Its metadata (with the name and sha256 of each file).
        files: Per kind (``"so"``, ``"model"``), the file's bytes.
    """

    key: str
    meta: dict
    files: dict[str, bytes]

    @property
    def size(self) -> int:
        """The bytes it carries."""
        return sum(len(b) for b in self.files.values()) + len(json.dumps(self.meta))


def package_kernels(problem: Problem) -> KernelPackage | None:
    """The problem's valid cache entry as a :class:`KernelPackage`, or None without one."""
    if kernel_cache.load_kernels(problem) is None:
        return None
    entry = kernel_store.read_entry(problem, kernel_cache.flags_of(None))
    if entry is None:
        return None
    files = {kind: kernel_store.read_file(entry, kind) for kind in entry.meta["files"]}
    return KernelPackage(entry.key, entry.meta, files)


def install_package(package: KernelPackage) -> str:
    """Install a package into this process's cache folder (once per process and key).

    Returns:
        What it did, one line: ``received ...`` (written), ``already cached here``, or why not
        (a file whose sha256 differs from its metadata, a cache folder that is not this user's).
    """
    with _lock:
        done = _installed.get(package.key)
    if done is not None:
        return done
    note = _install(package)
    kernel_store.record(package.key, note)
    with _lock:
        _installed[package.key] = note
    return note


def _install(package: KernelPackage) -> str:
    refused = _refusal(package)
    if refused is not None:
        return refused
    files = package.meta["files"]
    for kind, data in package.files.items():
        if kernel_store.sha256_hex(data) != files.get(kind, {}).get("sha256"):
            return f"not installed: the {kind} file arrived with another sha256 than its metadata's"
    folder = kernel_store.trusted_dir(create=True)
    if folder is None:
        return f"not installed: the cache folder {kernel_store.cache_dir()} is not this user's alone"
    meta_path = folder / f"{package.key}.json"
    try:
        here = json.loads(meta_path.read_text()).get("files")
    except (OSError, ValueError):
        here = None
    if here == files and all((folder / f["name"]).exists() for f in files.values()):
        return "already cached here"
    meta = {k: v for k, v in package.meta.items() if k != "files"}
    kernel_store.write_entry(
        folder,
        package.key,
        meta,
        {kind: (kernel_store.SUFFIXES[kind], data) for kind, data in package.files.items()},
    )
    return f"received from the client ({package.size / 1e6:.1f} MB, sha256 checked)"


def _refusal(package: KernelPackage) -> str | None:
    """Why a package must not be written (its key or a file name would name a path outside the
    cache folder, or the key is not that of its metadata), or None."""
    key, meta = package.key, package.meta
    try:
        kernel_store.check_key(key)
    except FileFormatError as e:
        return f"not installed: {e}"
    if not isinstance(meta, dict) or not isinstance(meta.get("material"), dict):
        return "not installed: the package's metadata have no key material"
    if kernel_store.entry_key(meta["material"]) != key:
        return f"not installed: the key {key!r} is not that of the package's key material"
    files = meta.get("files")
    if not isinstance(files, dict) or set(package.files) != set(files) or not files:
        return "not installed: the package's files are not those its metadata name"
    for kind, f in files.items():
        if kind not in kernel_store.SUFFIXES or not isinstance(f, dict):
            return f"not installed: a file of unknown kind {kind!r}"
        name = f.get("name")
        if not isinstance(name, str) or Path(name).name != name or not name.startswith(key):
            return f"not installed: the {kind} file's name {name!r} is not a file of the entry"
    return None
