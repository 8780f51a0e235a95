r"""Compiled interval kernels of the direct method, kept in an on-disk cache.

The kernels (:mod:`redres.solvers.kernels.build`: the interval step, its reverse derivative and
a Hessian-vector product, generated as C and compiled once per problem) give IPOPT the values
and sparsity of CasADi's own derivatives (:mod:`redres.solvers.kernels.nlp`) several times
faster. An entry of the cache (:mod:`redres.solvers.kernels.store`: where it is, whose it is, what
its key is made of) also holds the problem's model, so that a process that finds it builds
nothing symbolic: :func:`stored_model` restores ``problem.model`` from it (a solver hands it to the
problem, :func:`redres.solvers.kernels.restore_model`), its Functions deserialized on first use,
and its rollouts run on the compiled step.

**Never a wrong kernel.** An entry is used only if its metadata match the key, its files are this
user's (:func:`~redres.solvers.kernels.store.untrusted_reason`), each file's sha256 matches the
metadata (checked before it is loaded), the library loads, and at the entry's reference point
its values equal those the interpreted kernels gave at three points when it was made (to 1e-9):
milliseconds.
Anything else (corrupted, stale, unloadable, wrong) is deleted with a one-line note, and
rebuilt when compiling is allowed.

**Modes** (``compiled=`` of the direct build, or ``$REDRES_COMPILED``):

- ``None`` (default, ``auto``): use the cached kernels when a valid entry exists (the -O1 entry,
  else the quick -O0 one); on a cold cache solve on the interpreted path and start compiling
  them in the background (a low-priority process, once per problem;
  ``$REDRES_BACKGROUND_COMPILE=0`` turns this and the next off), so that a later solve of the
  problem (any start pose, this process or another) uses them (compile times:
  ``redres bench --only speed``) — except a solve estimated long (:func:`compile_first`: a
  long path's large N): it compiles the quick entry
  (:data:`~redres.solvers.kernels.build.QUICK_FLAGS`) first, solves on it, and starts the -O1
  compile in the background after;
- ``True``: use the entry, compiling it first (synchronously) if there is none;
- ``False``: the interpreted path only; the cache is not read.

A stage-2 search (:func:`~redres.search_initial_pose`) with the direct solver compiles the
kernels before it starts when its solves are estimated to cost more (or ``compiled=True``), and
sends them to its executor's workers.

Without a C compiler (``$CC``, ``gcc``, ``cc`` or ``clang`` on the PATH) nothing is compiled and
the interpreted path is used, with a one-line note (a ``UserWarning``, once per process); cached
kernels are still used. A compile that takes longer than ``$REDRES_COMPILE_TIMEOUT`` seconds
(default :data:`~redres.solvers.kernels.build.COMPILE_TIMEOUT`) is killed, with a one-line note.
Only ``constraints="penalty"`` with ``closure="penalty"`` and without ``expand``, on a backend that
takes derivative Functions (IPOPT), uses kernels (a fixed or a free initial pose); other builds are
always interpreted.
"""

from __future__ import annotations

import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ...model.symbolic.model import Model
from . import build as kernel_build
from . import store as kernel_store
from .build import (
    COMPILE_SECONDS_PER_INSTRUCTION,
    INTERPRETED_SECONDS_PER_INSTRUCTION,
    KERNEL_NAMES,
    MAX_KERNEL_SIZE,
    QUICK_COMPILE_SECONDS_PER_INSTRUCTION,
    QUICK_FLAGS,
    close,
    compile_entry,
    find_compiler,
)
from .model_entry import decode_value
from .nlp import Kernels
from .store import (
    Entry,
    cache_dir,
    note,
    read_entry,
    read_file,
    remove_entry,
    resolve_mode,
    trusted_dir,
    untrusted_reason,
)

if TYPE_CHECKING:
    from ...model.problem import Problem

__all__ = [
    "BACKGROUND",
    "BACKGROUND_JOB",
    "background_allowed",
    "background_main",
    "compile_in_background",
    "compile_kernels",
    "compile_pays_off",
    "compile_running",
    "ensure_kernels",
    "entry_path",
    "entry_signature",
    "flags_of",
    "kernels_for",
    "load_kernels",
    "start_background_compile",
    "stored_model",
]

_loaded: dict[tuple, Kernels] = {}  # per entry and state of its files: loaded once per process
_started: set[str] = set()  # keys whose background compile this process started
_first = threading.Lock()  # one compile-first at a time in this process
_failed: set[str] = set()  # keys whose compile failed in this process (not tried again here)
_lock = threading.Lock()


def flags_of(flags) -> tuple:
    """The compiler flags: ``flags`` if given, else :data:`~redres.solvers.kernels.build.FLAGS`."""
    return kernel_build.FLAGS if flags is None else tuple(flags)


def entry_path(problem: Problem, flags=None) -> Path:
    """The metadata file of the problem's cache entry (it may not exist)."""
    return kernel_store.entry_path(problem, flags_of(flags))


def entry_signature(problem: Problem, flags=None) -> tuple[int, int] | None:
    """(mtime [ns], size) of the problem's cache entry, None without one (see
    :func:`redres.solvers.kernels.store.entry_signature`)."""
    return kernel_store.entry_signature(problem, flags_of(flags))


def compile_pays_off(problem: Problem, solves: int) -> bool:
    """Whether compiling the kernels is estimated to cost less than ``solves`` interpreted solves.

    A compile is estimated at :data:`~redres.solvers.kernels.build.COMPILE_SECONDS_PER_INSTRUCTION`
    per instruction of the model's ``step``; an interpreted solve at 10 IPOPT iterations of
    :meth:`~redres.Problem.resource_estimate`, of which the kernels save most.
    """
    compile_s = COMPILE_SECONDS_PER_INSTRUCTION * problem.model.step.n_instructions()
    return 0.8 * solves * problem.resource_estimate()["solve_time"] > compile_s


#: A solve compiles the quick entry first when its interpreted estimate is at least this many
#: times the quick compile's (:func:`compile_first`).
COMPILE_FIRST_RATIO = 1.5


def compile_first(problem: Problem) -> bool:
    """Whether a cold solve of ``problem`` compiles its quick entry before it starts.

    When automatic compiles are allowed (:func:`background_allowed`), a C compiler is found and
    the step is small enough to compile, the solve compiles first if 10 interpreted IPOPT
    iterations, estimated at
    :data:`~redres.solvers.kernels.build.INTERPRETED_SECONDS_PER_INSTRUCTION` per interval and
    instruction of the step, cost :data:`COMPILE_FIRST_RATIO` times the quick compile
    (:data:`~redres.solvers.kernels.build.QUICK_COMPILE_SECONDS_PER_INSTRUCTION` per instruction)
    or more. Both grow with the step, so the rule is one of N: N >= 172 on these constants (a
    closed square of 320 waypoints), not the examples or a short line (N <= 100), whose
    interpreted solves take a second or two. A step with many pairs is cheaper per instruction
    interpreted than the constant says (see it), so there the rule compiles more eagerly than
    measured to pay.
    """
    if not background_allowed() or find_compiler() is None:
        return False
    # both estimates are per instruction of the step: decided by N before the step is built
    interpreted = 10 * INTERPRETED_SECONDS_PER_INSTRUCTION * problem.N
    if interpreted < COMPILE_FIRST_RATIO * QUICK_COMPILE_SECONDS_PER_INSTRUCTION:
        return False
    return problem.model.step.n_instructions() <= MAX_KERNEL_SIZE


def cached_kernels(problem: Problem) -> Kernels | None:
    """The problem's cached kernels: the -O1 entry, else the quick one, else None."""
    found = load_kernels(problem)
    return found if found is not None else load_kernels(problem, QUICK_FLAGS)


def _discard(entry_or_path, why: Exception) -> None:
    path = entry_or_path.meta_path if isinstance(entry_or_path, Entry) else entry_or_path
    kernel_store.record(path.stem, f"discarded the cached kernels ({why})")
    note(
        f"bad-{path.name}",
        f"redres: discarded the cached kernels {path.name} ({why}); this build runs on CasADi's "
        "derivatives, and rr.compile_kernels(problem) (or compiled=True) rebuilds them",
    )
    remove_entry(entry_or_path)


def _entry(problem: Problem, flags) -> Entry | None:
    """The problem's entry, or None; a stale or corrupted one is deleted with a note."""
    try:
        return read_entry(problem, flags_of(flags))
    except ValueError as e:
        _discard(entry_path(problem, flags), e)
        return None


def load_kernels(problem: Problem, flags=None) -> Kernels | None:
    """The problem's compiled kernels from the cache, or None if it has no valid entry.

    An entry that is stale (its metadata do not match the key), corrupted (sha256 mismatch, not
    loadable) or wrong (its values at the reference point differ) is deleted, with a one-line
    note; one that another user owns or may write is ignored (a note). Loaded once per process
    and entry.
    """
    entry = _entry(problem, flags)
    if entry is None:
        return None
    try:
        so = entry.file("so")
        st = so.stat()
        memo = (str(entry.meta_path), entry.signature, st.st_ino, st.st_mtime_ns, st.st_size)
        with _lock:
            found = _loaded.get(memo)
        if found is not None:
            return found
        read_file(entry, "so")  # its sha256, before anything loads it
        pattern = entry.meta["sparsity"]
        v, adj, hv = (ca.external(k, str(so)) for k in KERNEL_NAMES)
        kernels = Kernels(
            v,
            adj,
            hv,
            _step_on(v, entry.meta),
            so,
            _rows_cols(pattern["jac"]),
            _rows_cols(pattern["hess"]),
            flags is not None and tuple(flags) == QUICK_FLAGS,
        )
        if not _reproduces(kernels, entry.meta["reference"]):
            raise ValueError("wrong: its kernels disagree with the interpreted ones at its reference points")
    except Exception as e:  # never used: deleted (and rebuilt where compiling is allowed)
        _discard(entry, e)
        return None
    with _lock:
        _loaded[memo] = kernels
    kernel_store.record(entry.key, "loaded the kernels")
    return kernels


def _rows_cols(pattern: list[list[int]]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """A stored sparsity pattern ``[rows, cols]`` as the pair of int tuples :class:`Kernels` holds."""
    rows, cols = pattern
    return tuple(int(i) for i in rows), tuple(int(i) for i in cols)


def _reproduces(kernels: Kernels, points: list[dict]) -> bool:
    """Whether the loaded kernels give the values of the entry's reference points (to 1e-9 relative)."""
    for point in points:
        for k in (kernels.v, kernels.adj, kernels.hv):
            ref = point[k.name()]
            got = k.call([np.asarray(a, float) for a in ref["args"]])
            pairs = zip(got, ref["values"], strict=True)
            if not all(close(np.array(a, float).ravel(), b, 1e-9) for a, b in pairs):
                return False
    return True


def stored_model(problem: Problem) -> Model | None:
    """The problem's model restored from its cache entry (nothing symbolic built), or None.

    None unless the mode allows the cache (not ``$REDRES_COMPILED=0``), the entry is valid
    (:func:`load_kernels`) and holds the model. Each Function is deserialized on first use, after
    its sha256 is checked; the samplers and the verdict's measures compiled with the kernels
    (:func:`~redres.solvers.kernels.model_entry.verdict_functions`) load from the library, beside
    them, for the sampling and the verdict (:meth:`~redres.Model.numeric`); rollouts run on the
    compiled step. A solver hands it to the problem
    (:meth:`Problem.use_model <redres.Problem.use_model>`) before anything builds one.
    """
    try:
        if resolve_mode(None) is False:
            return None
    except Exception:  # a bad $REDRES_COMPILED is refused by the solve that reads it
        return None
    entry = _entry(problem, None)
    if entry is None or not entry.meta.get("model"):
        return None
    kernels = load_kernels(problem)
    if kernels is None:
        return None
    try:
        blob = entry.file("model").read_bytes()
        stored = entry.meta["model"]
        values = decode_value(stored["values"])
        functions = {p["name"]: _part_loader(blob, p) for p in stored["index"]["functions"]}
        memo = {tuple(p["name"]): _part_loader(blob, p) for p in stored["index"]["memo"]}
        for part in entry.meta.get("compiled_memo", ()):  # the verdict's Functions in the library,
            # beside the differentiable ones (a hard NLP differentiates the sampler)
            compiled = ("compiled", *part["key"])
            memo[compiled] = _library_loader(kernels.path, str(part["symbol"]))
    except (OSError, KeyError, TypeError, ValueError) as e:
        _discard(entry, ValueError(f"corrupted model: {e}"))
        return None
    return Model.restore(functions, memo, values, kernels.step)


def _part_loader(blob: bytes, part: dict):
    """A loader of one serialized Function of a stored model, checked against its sha256 first."""
    data = blob[int(part["offset"]) : int(part["offset"]) + int(part["size"])]

    def load() -> ca.Function:
        if kernel_store.sha256_hex(data) != part["sha256"]:
            raise RuntimeError(
                f"the stored model's {part['name']} is corrupted (sha256): delete {cache_dir()}"
            )
        return ca.Function.deserialize(data.decode())

    return load


def _library_loader(path: Path, symbol: str):
    """A loader of one Function compiled into an entry's library (checked with it: its sha256 when
    the kernels were loaded, its values against the interpreted Function when it was compiled)."""
    return lambda: ca.external(symbol, str(path))


def _step_on(kernel_v: ca.Function, meta: dict) -> ca.Function:
    """A Function with the signature of the model's ``step`` evaluated by the compiled ``kernel_v``."""
    names_in, names_out = meta["step"]["in"], meta["step"]["out"]
    lay = meta["layout"]
    sizes = dict(lay["inputs"]) | {"t": 1}
    sym = {nm: ca.MX.sym(nm, int(sizes[nm])) for nm in names_in}
    cost, F = kernel_v(ca.vertcat(*[sym[nm] for nm, _ in lay["inputs"]]), sym["t"])
    parts, at = {"cost": cost}, 0
    for nm, size in lay["states"]:
        parts[nm], at = F[at : at + int(size)], at + int(size)
    ins, outs = [sym[nm] for nm in names_in], [parts[nm] for nm in names_out]
    return ca.Function("step", ins, outs, names_in, names_out)


def kernels_for(problem: Problem, compiled: bool | None = None) -> Kernels | None:
    """The kernels a direct build uses in mode ``compiled`` (see the module docstring), or None.

    In ``auto`` mode a cold cache gives None: the solve runs interpreted and starts the compile
    in the background once it has finished (:func:`start_background_compile`), so that the
    compiler does not take the first solve's CPU; a solve estimated long (:func:`compile_first`)
    compiles the quick entry first (one compile at a time in this process) and runs on it.
    """
    mode = resolve_mode(compiled)
    if mode is False:
        return None
    found = load_kernels(problem) if mode else cached_kernels(problem)
    if found is not None:
        return found
    if mode is True:
        return None if compile_kernels(problem) is None else load_kernels(problem)
    if not compile_first(problem):
        return None
    with _first:
        found = load_kernels(problem, QUICK_FLAGS)  # another thread's compile of it, meanwhile
        if found is None and compile_kernels(problem, flags=QUICK_FLAGS) is not None:
            found = load_kernels(problem, QUICK_FLAGS)
    return found


def ensure_kernels(problem: Problem, compiled: bool | None, solves: int) -> Kernels | None:
    """The kernels before ``solves`` solves (stage 2): cached ones, else compiled now when
    ``compiled`` is True or, for None, when :func:`compile_pays_off`; None for False."""
    mode = resolve_mode(compiled)
    if mode is False:
        return None
    found = load_kernels(problem)
    if found is None and (mode is True or compile_pays_off(problem, solves)):
        compile_kernels(problem)
        found = load_kernels(problem)
    return found


def compile_kernels(
    problem: Problem, background: bool = False, force: bool = False, flags=None
) -> Path | subprocess.Popen | None:
    """Compile the problem's interval kernels into the cache, unless it has a valid entry.

    Later direct builds of any problem with the same fingerprint use the entry (any θ(t₀),
    stage-2 workers too). Compile times: ``redres bench --only speed``.

    Args:
        problem: The problem.
        background: Compile in a separate low-priority process (``nice`` 10) and return at
            once; the entry appears atomically when it is done (the child's notes and errors go
            to ``compile.log`` in the cache directory). None when a compile of this entry is
            already running.
        force: Compile even if a valid entry exists.
        flags: Compiler flags (part of the key).

    Returns:
        The library's path; the :class:`subprocess.Popen` of the background process; or None
        when no C compiler was found, the cache folder is not this user's, or compiling failed
        or ran out of time (with a one-line note; a compile that failed is not tried again in
        this process unless ``force``).
    """
    if not force and not background:
        found = load_kernels(problem, flags)
        if found is not None:
            return found.path
    size = problem.model.step.n_instructions()
    if size > MAX_KERNEL_SIZE:
        note(
            f"too-large-{size}",
            f"redres: the interval kernels of this problem are too large to compile (its step has {size} "
            f"> {MAX_KERNEL_SIZE} instructions): the direct method runs interpreted",
        )
        return None
    cc = find_compiler()
    if cc is None:
        note(
            "no-compiler",
            "redres: no C compiler ($CC, gcc, cc, clang) found: the direct method runs interpreted",
        )
        return None
    key = kernel_store.entry_key(kernel_store.key_material(problem, flags_of(flags)))
    if key in _failed and not force:
        return None  # noted when it failed
    try:
        if background:
            return compile_in_background(problem, force, flags)
        t0 = time.perf_counter()
        path = compile_entry(problem, cc, flags_of(flags))
        if path is None:
            _failed.add(key)
            kernel_store.record(key, "compiling the kernels failed (see the note)")
        else:
            kernel_store.record(key, f"compiled the kernels ({time.perf_counter() - t0:.0f} s)")
        return path
    except OSError as e:  # e.g. a read-only cache directory
        note(
            "unwritable",
            f"redres: could not compile into {cache_dir()} ({e}): the direct method runs interpreted",
        )
        return None
    except Exception as e:  # code generation failed: a missing speed-up, never an error
        note(
            f"codegen-{type(e).__name__}",
            f"redres: generating the kernels failed ({e!s:.160}): the direct method runs interpreted",
        )
        return None


# -- compiling in the background ------------------------------------------------------------------
#: The child process of a background compile (``python -c``: ``-m`` would import this module twice).
BACKGROUND_JOB = (
    "import sys; from redres.solvers.kernels.cache import background_main; "
    "sys.exit(background_main(sys.argv[1:]))"
)
#: Background compiles started by this process (kept so that they can be waited for).
BACKGROUND: list[subprocess.Popen] = []


def background_allowed() -> bool:
    """Whether a solve may start a background compile: ``$REDRES_BACKGROUND_COMPILE`` is not 0."""
    return os.environ.get("REDRES_BACKGROUND_COMPILE", "").strip().lower() not in ("0", "false", "no", "off")


def start_background_compile(problem: Problem) -> subprocess.Popen | None:
    """Start compiling the problem's kernels in the background, once per process and problem, when
    allowed (:func:`background_allowed`), a compiler is found, no other background compile runs
    (:func:`compile_running`; a later call starts it) and the kernels are small enough; quietly
    nothing otherwise."""
    if not background_allowed() or find_compiler() is None:
        return None
    key = kernel_store.entry_key(kernel_store.key_material(problem, flags_of(None)))
    with _lock:
        if key in _started:
            return None
    if compile_running():  # one at a time: a later solve of this problem starts it
        return None
    with _lock:
        if key in _started:
            return None
        _started.add(key)
    if problem.model.step.n_instructions() > MAX_KERNEL_SIZE:
        return None
    try:
        return compile_in_background(problem, False, None)
    except OSError:  # a read-only cache, a full disk: the interpreted path is enough
        return None


def compile_running() -> bool:
    """Whether a background compile of any entry holds its lock in the cache folder (one younger
    than the compile time limit plus a minute).

    A solve starts its background compile only when none runs: on a 2-core machine each compile
    of a work cell's kernels takes a core for half a minute and outlives the process that
    started it, so that back-to-back runs of several problems (a benchmark's cases, a
    search's screened problems) would otherwise compile side by side and slow every solve.
    """
    folder = trusted_dir()
    if folder is None:
        return False
    limit, now = kernel_build.compile_timeout() + 60, time.time()
    for lock in folder.glob("*.lock"):
        try:
            if now - lock.stat().st_mtime < limit:
                return True
        except OSError:  # finished meanwhile
            continue
    return False


def compile_in_background(problem: Problem, force: bool, flags) -> subprocess.Popen | None:
    """The background compile: the job pickled into a private temporary folder (never the cache),
    a lock file per entry so that one compile of it runs at a time."""
    folder = trusted_dir(create=True)
    if folder is None:
        return None
    key = kernel_store.entry_key(kernel_store.key_material(problem, flags_of(flags)))
    lock = folder / f"{key}.lock"
    if not _take(lock):
        return None
    job_dir = Path(tempfile.mkdtemp(prefix="redres-job-"))  # mode 0700, this user's
    job = job_dir / "job.pickle"
    kernel_store.write_private(
        job, pickle.dumps({"problem": problem, "force": force, "flags": flags_of(flags), "lock": str(lock)})
    )
    fd = os.open(folder / "compile.log", os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    try:
        proc = subprocess.Popen(
            [sys.executable, "-c", BACKGROUND_JOB, str(job)],
            stdin=subprocess.DEVNULL,
            stdout=fd,
            stderr=fd,
            start_new_session=True,
        )
    except OSError:
        shutil.rmtree(job_dir, ignore_errors=True)
        lock.unlink(missing_ok=True)
        raise
    finally:
        os.close(fd)
    BACKGROUND.append(proc)
    kernel_store.record(key, "compiling the kernels in the background")
    return proc


def _take(lock: Path) -> bool:
    """Create the lock file (True), or find one of a compile still running (False); a lock older
    than the compile time limit plus a minute is taken over."""
    for _ in range(2):
        try:
            os.close(os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
            return True
        except FileExistsError:
            try:
                age = time.time() - lock.stat().st_mtime
            except OSError:
                continue
            if age < kernel_build.compile_timeout() + 60:
                return False
            lock.unlink(missing_ok=True)
    return False


def background_main(argv: list[str]) -> int:
    """The background job: compile the kernels of the problem pickled in file ``argv[0]``.

    The job file is read only when it and its folder are this user's and nobody else may write
    them (as the cache itself); it is deleted with its folder once read.
    """
    job = Path(argv[0])
    try:
        reason = untrusted_reason(job.parent) or untrusted_reason(job)
    except OSError as e:
        reason = str(e)
    if reason is not None:
        print(f"redres: refused the compile job {job}: {reason}", file=sys.stderr)
        return 2
    try:
        data = job.read_bytes()
    finally:
        shutil.rmtree(job.parent, ignore_errors=True)
    spec = pickle.loads(data)
    try:
        os.nice(10)
    except OSError:
        pass
    try:
        return 0 if compile_kernels(spec["problem"], force=spec["force"], flags=spec["flags"]) else 1
    finally:
        Path(spec["lock"]).unlink(missing_ok=True)
