"""The kernel cache trusts only what this user wrote, and a compiler that hangs is stopped.

- A library in a cache folder (or an entry) that another user owns or that group or others may
  write is never loaded (its constructor would run before any check), with a one-line note;
  nothing is compiled into such a folder; the folder is created with mode 0700, its files 0600.
- A background compile's job is never read from a place another user can write.
- A compile that takes longer than ``$REDRES_COMPILE_TIMEOUT`` is killed (with the processes the
  compiler started) and the solve runs interpreted, with a one-line note; a compiler dies with
  the redres process that started it (a SIGKILL too), and the ``build-*`` folders of compiles
  whose process is gone are removed when the next compile starts.
- A kernel package whose key or file names would leave the worker's cache is not written.
"""

from __future__ import annotations

import json
import os
import pickle
import stat
import subprocess
import sys
import time
from pathlib import Path

import pytest

import redres as rr
from redres.solvers.kernels import build as kernel_build
from redres.solvers.kernels import cache as kernel_cache
from redres.solvers.kernels import store as kernel_store

needs_cc = pytest.mark.skipif(kernel_build.find_compiler() is None, reason="no C compiler")
needs_root = pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="chown needs root")

PLANTED = r"""
#include <stdio.h>
__attribute__((constructor)) static void planted(void) {
    FILE *f = fopen("%s", "w");
    if (f) fclose(f);
}
int kernel_v(void) { return 0; }
"""


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty, not yet created cache folder; -O0 kernels; fresh one-line notes."""
    monkeypatch.setenv("REDRES_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(kernel_build, "FLAGS", ("-O0", "-fPIC", "-shared"))
    monkeypatch.setattr(kernel_store, "_noted", set())
    monkeypatch.setattr(kernel_cache, "_failed", set())
    return tmp_path / "cache"


def _plant(cache: Path, problem, tmp_path: Path) -> Path:
    """A library whose constructor creates a marker file, planted as the problem's entry with the
    sha256 written into the metadata (what someone who can write the folder can do); the marker."""
    marker = tmp_path / "constructor-ran"
    src = tmp_path / "planted.c"
    src.write_text(PLANTED % marker)
    so = tmp_path / "planted.so"
    subprocess.run([kernel_build.find_compiler(), "-shared", "-fPIC", str(src), "-o", str(so)], check=True)
    material = kernel_store.key_material(problem, kernel_build.FLAGS)
    key = kernel_store.entry_key(material)
    cache.mkdir(mode=0o700, exist_ok=True)
    target = cache / f"{key}-{'0' * 12}.so"
    target.write_bytes(so.read_bytes())
    sha = kernel_store.sha256_hex(target.read_bytes())
    meta = {"material": material, "files": {"so": {"name": target.name, "sha256": sha}}}
    (cache / f"{key}.json").write_text(json.dumps(meta))
    for p in cache.iterdir():
        p.chmod(0o600)
    return marker


@needs_cc
def test_a_library_in_a_folder_others_may_write_is_never_loaded(cache, tmp_path, monkeypatch):
    pb = rr.examples.paper_problem(False)
    marker = _plant(cache, pb, tmp_path)
    cache.chmod(0o777)
    with pytest.warns(UserWarning, match=r"writable by group or others \(mode 0777\): not used") as notes:
        assert kernel_cache.load_kernels(pb) is None
        assert rr.compile_kernels(pb) is None  # nothing compiled into it
        sol = rr.solve_direct(pb, compiled=True)
    assert len([w for w in notes if "not used" in str(w.message)]) == 1  # one line, once
    assert not marker.exists()  # its constructor never ran
    assert rr.build_direct(pb, compiled=True).nlpsol.name() == "redres_direct" and sol.converged
    assert len(list(cache.glob("*.json"))) == 1  # not ours to delete or rewrite
    assert not list(cache.glob("build-*"))


@needs_cc
def test_an_entry_others_may_write_is_ignored_in_a_private_folder(cache, tmp_path):
    pb = rr.examples.paper_problem(False)
    marker = _plant(cache, pb, tmp_path)
    meta = next(cache.glob("*.json"))
    meta.chmod(0o664)
    with pytest.warns(UserWarning, match=r"ignored the cached kernels .*writable by group or others"):
        assert kernel_cache.load_kernels(pb) is None
    meta.chmod(0o600)
    next(cache.glob("*.so")).chmod(0o666)
    with pytest.warns(UserWarning, match=r"ignored the cached kernels .*\.so \(writable by group"):
        assert kernel_cache.load_kernels(pb) is None
    assert not marker.exists()


@needs_cc
@needs_root
def test_an_entry_another_user_owns_is_ignored(cache, tmp_path):
    pb = rr.examples.paper_problem(False)
    marker = _plant(cache, pb, tmp_path)
    os.chown(next(cache.glob("*.so")), 65534, 65534)
    with pytest.warns(UserWarning, match=r"owned by uid 65534, not by this user"):
        assert kernel_cache.load_kernels(pb) is None
    assert not marker.exists()


@needs_cc
def test_the_cache_folder_is_created_private_and_its_files_are_the_users_only(cache):
    pb = rr.examples.paper_problem(False)
    assert rr.compile_kernels(pb).exists()
    assert stat.S_IMODE(cache.stat().st_mode) == 0o700
    files = list(cache.iterdir())
    assert {p.suffix for p in files} == {".json", ".so", ".model"}
    assert all(stat.S_IMODE(p.stat().st_mode) == 0o600 for p in files)
    assert kernel_cache.load_kernels(pb) is not None


class _Marker:
    """Unpickling it creates a folder: a pickle that runs code."""

    def __init__(self, path: Path):
        self.path = str(path)

    def __reduce__(self):
        return (os.mkdir, (self.path,))


def test_a_compile_job_in_a_folder_others_may_write_is_never_unpickled(tmp_path, capsys):
    shared = tmp_path / "shared"
    shared.mkdir()
    shared.chmod(0o777)
    job = shared / "job.pickle"
    job.write_bytes(pickle.dumps(_Marker(tmp_path / "unpickled")))
    job.chmod(0o600)
    assert kernel_cache.background_main([str(job)]) == 2
    assert not (tmp_path / "unpickled").exists()
    assert "refused the compile job" in capsys.readouterr().err and job.exists()


@needs_cc
def test_a_background_compile_keeps_its_job_out_of_the_cache_and_one_runs_at_a_time(cache):
    pb = rr.examples.paper_problem(False)
    job = rr.compile_kernels(pb, background=True)
    assert rr.compile_kernels(pb, background=True) is None  # the same entry is being compiled
    assert not list(cache.glob("*.pickle"))
    assert job.wait(timeout=300) == 0, (cache / "compile.log").read_text()
    assert kernel_cache.load_kernels(pb) is not None and not list(cache.glob("*.lock"))


def test_a_compiler_that_hangs_is_killed_at_the_time_limit(cache, tmp_path, monkeypatch):
    """The fake compiler starts a child that sleeps: both are gone when compile_kernels returns."""
    pid_file = tmp_path / "child.pid"
    cc = tmp_path / "hanging-cc"
    cc.write_text(f"#!/bin/sh\nsleep 60 &\necho $! > {pid_file}\nwait\n")
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    monkeypatch.setenv("REDRES_COMPILE_TIMEOUT", "0.5")
    pb = rr.examples.paper_problem(False)
    t = time.perf_counter()
    with pytest.warns(UserWarning, match=r"longer than 0\.5 s .*REDRES_COMPILE_TIMEOUT.*runs interpreted"):
        sol = rr.solve_direct(pb, compiled=True)
    assert time.perf_counter() - t < 30
    assert sol.converged and rr.build_direct(pb, compiled=True).nlpsol.name() == "redres_direct"
    pid = int(pid_file.read_text())
    for _ in range(50):  # killed: gone, or a zombie until init reaps it
        try:
            os.kill(pid, 0)
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (ProcessLookupError, FileNotFoundError):
            break
        if state in ("Z", "X"):
            break
        time.sleep(0.05)
    else:
        pytest.fail(f"the compiler's child {pid} is still running")
    monkeypatch.setenv("REDRES_COMPILE_TIMEOUT", "soon")
    with pytest.raises(rr.InvalidOptionError, match="REDRES_COMPILE_TIMEOUT"):
        kernel_build.compile_timeout()


def test_the_entry_key_covers_every_module_of_the_model_packages(monkeypatch):
    """A change to any module of redres.model (one in a sub-package too) makes a new key: stale
    kernels and saved models are never taken for the changed code's."""
    before = kernel_store.source_hash()
    read = Path.read_bytes

    def edited(self):
        data = read(self)
        return data + b"# edited" if self.as_posix().endswith("model/world/geometry/exact.py") else data

    monkeypatch.setattr(Path, "read_bytes", edited)
    kernel_store.source_hash.cache_clear()
    try:
        assert kernel_store.source_hash() != before
    finally:
        monkeypatch.undo()
        kernel_store.source_hash.cache_clear()
    assert kernel_store.source_hash() == before


def _package(key: str | None = None, name: str | None = None, material: dict | None = None):
    """A well-formed kernel package (made-up bytes, their true sha256) with ``key`` or a file
    name put in its place."""
    from redres.solvers.kernels import KernelPackage

    material = {"fingerprint": "made up"} if material is None else material
    real = kernel_store.entry_key(material)
    key = real if key is None else key
    data = b"\x7fELF not really"
    sha = kernel_store.sha256_hex(data)
    meta = {"material": material, "files": {"so": {"name": name or f"{real}-{sha[:12]}.so", "sha256": sha}}}
    return KernelPackage(key, meta, {"so": data})


@pytest.mark.parametrize(
    ("key", "name", "why"),
    [
        ("../../outside", None, r"the cache entry's key '\.\./\.\./outside' is not a plain file name"),
        ("a/b", None, r"is not a plain file name"),
        ("0" * 32, None, r"is not that of the package's key material"),  # hex, but another entry's
        (None, "../../outside.so", r"the so file's name '\.\./\.\./outside\.so' is not a file of the entry"),
    ],
)
def test_a_package_whose_key_or_file_names_leave_the_cache_is_refused(cache, tmp_path, key, name, why):
    """Before: a key holding ../ was written outside the worker's cache, 'received (sha256 checked)'."""
    from redres.solvers.kernels import install_package
    from redres.solvers.kernels import ship as kernel_ship

    kernel_ship._installed.clear()
    note = install_package(_package(key, name))
    assert note.startswith("not installed: ") and __import__("re").search(why, note), note
    assert sorted(p.name for p in tmp_path.rglob("*")) == []  # nothing written anywhere, the cache not made


def test_a_well_formed_package_is_written_only_inside_the_cache(cache, tmp_path):
    from redres.solvers.kernels import install_package
    from redres.solvers.kernels import ship as kernel_ship

    kernel_ship._installed.clear()
    package = _package()
    assert install_package(package).startswith("received from the client")
    assert {p.parent for p in tmp_path.rglob("*")} == {tmp_path, cache}
    assert sorted(p.suffix for p in cache.iterdir()) == [".json", ".so"]
    with pytest.raises(rr.FileFormatError, match="not 32 lowercase hex digits"):
        kernel_store.write_entry(cache, "x" * 32, {}, {"so": (".so", b"")})
    with pytest.raises(rr.FileFormatError, match=r"must end '\.so', not '/\.\./x'"):
        kernel_store.write_entry(cache, package.key, {}, {"so": ("/../x", b"")})


KILLED_PARENT = """
import sys
from redres.solvers.kernels import build
build.run_compiler([sys.argv[1]], 600)
"""


def test_a_compiler_dies_with_the_redres_process_that_started_it(tmp_path):
    """Before: a SIGKILLed Python left its compiler running (16 minutes in one case)."""
    pid_file = tmp_path / "child.pid"
    cc = tmp_path / "slow-cc"
    cc.write_text(f"#!/bin/sh\nsleep 60 &\necho $! > {pid_file}\nwait\n")
    cc.chmod(0o755)
    env = dict(os.environ, PYTHONPATH=str(Path(rr.__file__).parents[1]))
    parent = subprocess.Popen([sys.executable, "-c", KILLED_PARENT, str(cc)], env=env)
    for _ in range(200):
        if pid_file.exists() and pid_file.read_text().strip():
            break
        time.sleep(0.05)
    pid = int(pid_file.read_text())
    assert _running(pid)
    parent.kill()  # SIGKILL: nothing of redres runs after it
    parent.wait()
    t = time.perf_counter()
    while _running(pid) and time.perf_counter() - t < 5:
        time.sleep(0.05)
    assert not _running(pid), f"the compiler's child {pid} outlived redres by 5 s"


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (ProcessLookupError, FileNotFoundError):
        return False
    return state not in ("Z", "X")


def test_stale_build_folders_are_removed_when_the_next_compile_starts(cache, tmp_path, monkeypatch):
    """Before: a SIGKILLed compile's build-* folder stayed until a day later."""
    cache.mkdir(mode=0o700)
    dead = subprocess.Popen(["true"])
    dead.wait()
    host = __import__("socket").gethostname()
    folders = {name: cache / f"build-{name}" for name in ("dead", "mine", "old", "young", "elsewhere")}
    for f in folders.values():
        f.mkdir()
        (f / "kernels.c").write_text("int x;")
    (folders["dead"] / "owner").write_text(f"{host} {dead.pid} 1\n")
    kernel_build.claim_build_folder(folders["mine"])  # this process: still compiling
    (folders["elsewhere"] / "owner").write_text(f"another-host-{host} 1 1\n")
    hour_ago = time.time() - 3600
    os.utime(folders["old"], (hour_ago, hour_ago))  # no owner file (an older redres), an hour old
    cc = tmp_path / "failing-cc"
    cc.write_text("#!/bin/sh\necho 'error: no' >&2\nexit 1\n")
    cc.chmod(0o755)
    monkeypatch.setenv("CC", str(cc))
    with pytest.warns(UserWarning, match="compiling the kernels with .* failed"):
        assert rr.compile_kernels(rr.examples.paper_problem(False)) is None
    assert sorted(p.name for p in cache.glob("build-*")) == ["build-elsewhere", "build-mine", "build-young"]
