r"""Compiled interval kernels of the direct method, kept in an on-disk cache (issue 15).

Everything IPOPT asks of the multiple-shooting NLP (:mod:`redres.direct`) is, interval by
interval, a function of that interval's variables z_k = (θ_k, θ_{n+1,k}, v_k, v_{k+1})
(nz = n + 1 + 2(n − m) numbers) and its start time t_k. Three small kernels cover it:

- ``kernel_v``: f_k, the running cost integrated over the interval, and F_k = (θ_{k+1},
  θ_{n+1,k+1}) by the model's ``step``;
- ``adj1_kernel_v``: its reverse derivative σ∇f_k + (∂F_k/∂z)ᵀμ for seeds (σ, μ): ∇f_k with
  (1, 0), the rows of ∂F_k/∂z with (0, e_i);
- ``kernel_hv``: ∇²_z(σ f_k + μᵀF_k) d, a Hessian-vector product (forward over reverse); the
  Hessian block is its product with the nz unit vectors.

Small kernels compile in seconds and run fast. Measured on panda_pose_problem(): 7 k, 20 k and
59 k instructions, 20 s of gcc at -O1 (unloaded machine), the Hessian of all 50 intervals in
8 ms on two threads; the
fused Hessian kernel (307 k instructions in one C function) had taken gcc more than 11 minutes
and 4.8 GB at -O1, and its code (compiled with CasADi's avoid_stack) took 75 ms. The NLP takes
CasADi's sparsity patterns of the Jacobian and Hessian blocks (stored with the entry), so that
IPOPT and its linear solver see the interpreted NLP exactly.

:func:`compile_kernels` writes them as C (CasADi's code generator), compiles them into one shared
library with the system's C compiler and stores it here; :func:`kernel_nlp` assembles the NLP's
objective, constraints, gradient, constraint Jacobian and Lagrangian Hessian from the mapped
kernels (the terms outside the intervals, D and the extra constraint groups, are differentiated
by CasADi as on the interpreted path). It is the interpreted NLP evaluated by compiled code: the
same iterates and optimum (Q* equal to rounding).

**Where and under which name.** ``$REDRES_CACHE``, else ``$XDG_CACHE_HOME/redres``, else
``~/.cache/redres``. An entry is ``<key>.json`` (what the key was made of, the library's
sha256 and file name, the compiler and the compile time) and ``<key>-<sha256[:12]>.so``. The
key hashes the problem's :meth:`~redres.Problem.fingerprint` (θ(t₀) is not in it: one entry
serves every start pose and every stage-2 worker), the content hash of the model's ``step``,
:data:`KERNEL_VERSION`, the compiler flags and CasADi's version.

**Never a wrong kernel.** A library is written to a temporary file and moved into place with
``os.replace`` (never written into: a loaded library is mapped into memory, and writing into it
crashed the process), under a name that contains its sha256, so that a rebuilt library is never
confused with a loaded one. An entry is used only if its metadata match the key, the library's
sha256 matches the metadata (checked before it is loaded), it loads, and at a random point its
values equal the interpreted ``step``'s and its derivatives match central differences. Anything
else (corrupted, stale, unloadable) is deleted, and rebuilt when compiling is allowed.

**Modes** (``compiled=`` of the direct build, or ``$REDRES_COMPILED``):

- ``None`` (default, ``auto``): use the cached kernels when a valid entry exists; on a cold cache
  solve on the interpreted path and compile nothing (compiling took 0.8 s for the paper's
  example, 9 s for panda_problem(), 20 s for panda_pose_problem() and 18 s for
  planar_problem(20) on an unloaded 2-core machine): call
  :func:`compile_kernels` once, e.g. in the background, and later builds (stage-2 workers too)
  find the entry;
- ``True``: use the entry, compiling it first (synchronously) if there is none;
- ``False``: the interpreted path only.

A stage-2 search (:func:`~redres.search_initial_pose`) with the direct solver compiles the
kernels before it starts unless told ``compiled=False``: its many solves pay for it.

Without a C compiler (``$CC``, ``gcc``, ``cc`` or ``clang`` on the PATH) nothing is compiled and
the interpreted path is used, with a one-line note (a ``UserWarning``, once per process); cached
kernels are still used. Only ``constraints="penalty"`` with ``periodic="penalty"`` and without
``expand`` uses kernels (a fixed or a free initial pose); other builds are always interpreted.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import pickle
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import warnings
import weakref
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

from ..exceptions import InvalidOptionError
from ..model.kinematics import function_hash

if TYPE_CHECKING:
    from ..model.problem import Problem

__all__ = [
    "COMPILE_SECONDS_PER_INSTRUCTION",
    "FLAGS",
    "KERNEL_VERSION",
    "MAX_KERNEL_SIZE",
    "Kernels",
    "cache_dir",
    "compile_kernels",
    "compile_pays_off",
    "entry_path",
    "entry_signature",
    "find_compiler",
    "kernel_functions",
    "kernel_nlp",
    "kernels_for",
    "load_kernels",
    "note",
    "resolve_mode",
    "resolve_threads",
]

#: The layout of the kernels (inputs, outputs, variable order); part of every cache key.
KERNEL_VERSION = "4"

#: Compiler flags (part of the key). -O1 against -O0 on panda_pose_problem(): the Hessian 2.1× and
#: the Jacobian 2.2× faster, for 35 s of compiler CPU against 5 s.
FLAGS = ("-O1", "-fPIC", "-shared")

#: Largest ``step`` (in CasADi instructions) whose kernels are compiled; ``kernel_hv`` is about 8×
#: as large (panda_pose_problem(): 6 988 -> 58 627, 20 s of gcc at -O1; planar_problem(20):
#: 5 617 -> 48 135, 17–22 s). -O2 took 96 s on planar_problem(20) for a Hessian no faster.
MAX_KERNEL_SIZE = 30_000

#: Seconds of gcc -O1 per instruction of ``step`` (panda_pose_problem(): 20 s for 6 988).
COMPILE_SECONDS_PER_INSTRUCTION = 3e-3

_NAMES = ("kernel_v", "adj1_kernel_v", "kernel_hv")
_noted: set[str] = set()
_step_hashes: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_lock = threading.Lock()


class Kernels(NamedTuple):
    """The loaded kernels of one problem.

    Attributes:
        v: ``(z (nz,), t) -> (f_k, F_k (n+1,))``, differentiable once (reverse mode).
        adj: ``(z, t, f_k, F_k, sigma, mu (n+1,)) -> (σ∇f_k + (∂F_k/∂z)ᵀμ (nz,), ∂/∂t)``.
        hv: ``(z, t, mu, sigma, d (nz,)) -> ∇²_z(σ f_k + μᵀF_k) d (nz,)``.
        path: The shared library they were loaded from.
        jac_pattern: The structural nonzeros (rows, cols) of ∂F_k/∂z, as CasADi finds them.
        hess_pattern: The structural nonzeros (rows <= cols) of the Hessian block.
    """

    v: ca.Function
    adj: ca.Function
    hv: ca.Function
    path: Path
    jac_pattern: tuple[tuple[int, ...], tuple[int, ...]]
    hess_pattern: tuple[tuple[int, ...], tuple[int, ...]]


def cache_dir() -> Path:
    """The cache directory: ``$REDRES_CACHE``, else ``$XDG_CACHE_HOME/redres``, else ``~/.cache/redres``."""
    root = os.environ.get("REDRES_CACHE")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "redres")
    return Path(root).expanduser()


def find_compiler() -> str | None:
    """The C compiler: ``$CC`` if set and found, else ``gcc``, ``cc`` or ``clang`` on the PATH; or None."""
    cc = os.environ.get("CC", "").strip()
    if cc and shutil.which(cc):
        return shutil.which(cc)
    for name in ("gcc", "cc", "clang"):
        path = shutil.which(name)
        if path:
            if cc:
                note(f"cc-{cc}", f"redres: $CC = {cc!r} is not a command on the PATH; compiling with {path}")
            return path
    return None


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


def resolve_threads(threads: int | None) -> int:
    """Threads that evaluate the kernels' Jacobian and Hessian products inside an IPOPT iteration.

    ``threads`` if given (>= 1), else ``$REDRES_THREADS``, else 1 in a worker (a thread other
    than the main one, or a child process: stage 2 parallelizes over solves there) and the
    cores this process may use (at most 8) in the main thread. Two threads took the Hessian of
    planar_problem(20) from 97 to 54 ms on two cores.
    """
    if threads is None:
        env = os.environ.get("REDRES_THREADS", "").strip()
        if env:
            try:
                threads = int(env)
            except ValueError:
                raise InvalidOptionError(f"$REDRES_THREADS must be an integer >= 1, got {env!r}") from None
        elif threading.current_thread() is not threading.main_thread() or mp.parent_process() is not None:
            return 1
        else:
            cores = (
                os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else range(os.cpu_count() or 1)
            )
            return max(1, min(len(cores), 8))
    if isinstance(threads, (bool, np.bool_)) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise InvalidOptionError(f"threads (or $REDRES_THREADS) must be an integer >= 1, got {threads!r}")
    return int(threads)


def note(key: str, message: str) -> None:
    """A one-line note (UserWarning), once per process and key."""
    with _lock:
        if key in _noted:
            return
        _noted.add(key)
    warnings.warn(message, UserWarning, stacklevel=4)


# -- the kernels ---------------------------------------------------------------------------------
def _sizes(problem: Problem) -> tuple[int, int, int]:
    """n, n − m and the interval's variable count nz = n + 1 + 2(n − m)."""
    n, r = problem.n, problem.model.redundancy
    return n, r, n + 1 + 2 * r


def kernel_functions(problem: Problem) -> tuple[ca.Function, ...]:
    """The interval kernels (:data:`_NAMES`) as interpreted SX Functions, exactly as compiled.

    About a second for a 7-dof arm; loading a cached entry never builds them.
    """
    model = problem.model
    n, r, nz = _sizes(problem)
    z, t, d = ca.SX.sym("z", nz), ca.SX.sym("t"), ca.SX.sym("d", nz)
    mu, sigma = ca.SX.sym("mu", n + 1), ca.SX.sym("sigma")
    th1, te1, cost = model.step(z[:n], z[n], z[n + 1 : n + 1 + r], z[n + 1 + r :], t)
    F, f = ca.vertcat(th1, te1), ca.sum1(cost)
    opts = {"cse": True}
    kv = ca.Function("kernel_v", [z, t], [f, F], ["z", "t"], ["f", "F"], opts)
    Hd = ca.jtimes(ca.gradient(sigma * f + ca.dot(mu, F), z), z, d)
    khv = ca.Function("kernel_hv", [z, t, mu, sigma, d], [Hd], ["z", "t", "mu", "sigma", "d"], ["Hd"], opts)
    return kv, kv.reverse(1), khv


def _patterns(problem: Problem) -> dict:
    """The structural nonzeros of ∂F_k/∂z and of the upper Hessian block (CasADi's, from ``step``).

    The NLP on the kernels uses exactly these, so that IPOPT sees the interpreted NLP's sparsity
    (its linear solver then orders and pivots the same way).
    """
    n, r, nz = _sizes(problem)
    z, t = ca.SX.sym("z", nz), ca.SX.sym("t")
    mu, sigma = ca.SX.sym("mu", n + 1), ca.SX.sym("sigma")
    th1, te1, cost = problem.model.step(z[:n], z[n], z[n + 1 : n + 1 + r], z[n + 1 + r :], t)
    F = ca.vertcat(th1, te1)
    jac = ca.jacobian_sparsity(F, z)
    hess = ca.triu(ca.jacobian_sparsity(ca.gradient(sigma * ca.sum1(cost) + ca.dot(mu, F), z), z))
    return {
        "jac": [list(jac.get_triplet()[0]), list(jac.get_triplet()[1])],
        "hess": [list(hess.get_triplet()[0]), list(hess.get_triplet()[1])],
    }


def _material(problem: Problem, flags) -> dict:
    """What the cache key of a problem's entry is made of."""
    flags = FLAGS if flags is None else tuple(flags)
    return {
        "fingerprint": problem.fingerprint(),
        "step": _step_hash(problem.model),
        "kernel_version": KERNEL_VERSION,
        "flags": list(flags),
        "casadi": ca.__version__,
    }


def _step_hash(model) -> str:
    """The content hash of a model's ``step`` (30-40 ms for a 7-dof arm), once per model."""
    with _lock:
        found = _step_hashes.get(model)
    if found is None:
        found = function_hash(model.step)
        with _lock:
            _step_hashes[model] = found
    return found


def _key(material: dict) -> str:
    return hashlib.sha256(json.dumps(material, sort_keys=True).encode()).hexdigest()[:32]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _children_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _remove(*paths: Path) -> None:
    for p in paths:
        try:
            p.unlink()
        except OSError:  # gone already, or a read-only cache: never an error
            pass


def _close(a, b, rtol: float) -> bool:
    """Finite and equal to ``rtol`` relative to the larger magnitude (plus 1)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = 1.0 + max(np.abs(a).max(initial=0.0), np.abs(b).max(initial=0.0))
    finite = np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    return bool(finite and a.shape == b.shape and np.abs(a - b).max(initial=0.0) <= rtol * scale)


def _validate(problem: Problem, kernels: Kernels, seed: int) -> bool:
    """Whether loaded kernels are this problem's, checked at a random point.

    Values against the interpreted ``step`` (to 1e-9 relative); the gradient and the Jacobian
    rows (``adj1_kernel_v``) against its central differences, and the Hessian (``kernel_hv``
    times the unit vectors) against central differences of the loaded gradient of the
    Lagrangian (to 1e-5 relative). A kernel of another problem or model is off by far more.
    """
    model = problem.model
    n, r, nz = _sizes(problem)
    rng = np.random.default_rng(seed)

    def ref(z, t):
        th1, te1, cost = model.step(z[:n], z[n], z[n + 1 : n + 1 + r], z[n + 1 + r :], t)
        return float(np.sum(np.array(cost))), np.concatenate([np.array(th1).ravel(), np.array(te1).ravel()])

    for _ in range(5):  # a point where the interpreted step is finite
        base = rng.uniform(-1.0, 1.0, n) if problem.theta0 is None else problem.theta0
        z = np.concatenate(
            [base + rng.normal(0, 0.05, n), [rng.uniform(0, 0.1)], rng.uniform(-0.3, 0.3, 2 * r)]
        )
        t = float(rng.uniform(problem.t0, problem.tf - problem.h))
        f0, F0 = ref(z, t)
        if np.isfinite(f0) and np.all(np.isfinite(F0)):
            break
    else:
        return False
    f1, F1 = (np.array(x, float).ravel() for x in kernels.v(z, t))
    if not (_close(f1, [f0], 1e-9) and _close(F1, F0, 1e-9)):
        return False

    def adj(zz, sigma, mu):  # σ∇f + Jᵀμ by the loaded reverse kernel
        fz, Fz = kernels.v(zz, t)
        return np.array(kernels.adj(zz, t, fz, Fz, sigma, mu)[0], float).ravel()

    eps = 1e-6
    E = np.eye(nz) * eps
    fd_g, fd_J = np.zeros(nz), np.zeros((n + 1, nz))
    for j in range(nz):
        (fp, Fp), (fm, Fm) = ref(z + E[j], t), ref(z - E[j], t)
        fd_g[j], fd_J[:, j] = (fp - fm) / (2 * eps), (Fp - Fm) / (2 * eps)
    grad = adj(z, 1.0, np.zeros(n + 1))
    jac = np.array([adj(z, 0.0, e) for e in np.eye(n + 1)])
    if not (_close(grad, fd_g, 1e-5) and _close(jac, fd_J, 1e-5)):
        return False
    outside = np.ones_like(jac, bool)
    outside[kernels.jac_pattern] = False
    if np.any(jac[outside] != 0):  # the pattern misses an entry
        return False
    mu, sigma = rng.uniform(-1, 1, n + 1), float(rng.uniform(0.5, 1.5))
    fd_H = np.column_stack([(adj(z + e, sigma, mu) - adj(z - e, sigma, mu)) / (2 * eps) for e in E])
    H = np.column_stack([np.array(kernels.hv(z, t, mu, sigma, e), float).ravel() for e in np.eye(nz)])
    outside = np.ones_like(H, bool)
    outside[kernels.hess_pattern] = False
    outside[kernels.hess_pattern[::-1]] = False
    return _close(H, fd_H, 1e-5) and not np.any(H[outside] != 0)


# -- the cache -----------------------------------------------------------------------------------
def entry_path(problem: Problem, flags=None) -> Path:
    """The metadata file of the problem's cache entry (it may not exist)."""
    return cache_dir() / f"{_key(_material(problem, flags))}.json"


def entry_signature(problem: Problem) -> tuple[int, int] | None:
    """(mtime [ns], size) of the problem's cache entry, None without one: a memo of a build
    that used (or failed to use) an entry is not reused once the entry was replaced."""
    try:
        st = entry_path(problem).stat()
    except OSError:
        return None
    return (st.st_mtime_ns, st.st_size)


def compile_pays_off(problem: Problem, solves: int) -> bool:
    """Whether compiling the kernels is estimated to cost less than ``solves`` interpreted solves.

    A compile takes about 3e-3 s per instruction of the model's ``step`` at -O1 (measured: 0.8 s
    for the paper's example, 9–22 s for the 7-dof arms and planar_problem(20)); an interpreted
    solve about 10 IPOPT iterations of :meth:`~redres.Problem.resource_estimate`, of which the
    kernels save most.
    """
    compile_s = COMPILE_SECONDS_PER_INSTRUCTION * problem.model.step.n_instructions()
    return 0.8 * solves * problem.resource_estimate()["solve_time"] > compile_s


def load_kernels(problem: Problem, flags=None) -> Kernels | None:
    """The problem's compiled kernels from the cache, or None if it has no valid entry.

    An entry that is stale (its metadata do not match the key), corrupted (sha256 mismatch, not
    loadable) or wrong (fails the check at a random point) is deleted, with a one-line note.
    """
    material = _material(problem, flags)
    key = _key(material)
    d = cache_dir()
    meta_path = d / f"{key}.json"
    if not meta_path.exists():
        return None
    so = None
    try:
        meta = json.loads(meta_path.read_text())
        if meta.get("material") != material:
            raise ValueError("stale: its key material differs")
        name = str(meta["so"])
        if Path(name).name != name or not name.startswith(key):
            raise ValueError(f"corrupted: library name {name!r}")
        so = d / name
        if _sha256(so) != meta["sha256"]:  # before anything loads it
            raise ValueError("corrupted: the library's sha256 differs")
        pattern = meta["sparsity"]
        loaded = Kernels(
            *(ca.external(k, str(so)) for k in _NAMES),
            so,
            tuple(tuple(int(i) for i in x) for x in pattern["jac"]),
            tuple(tuple(int(i) for i in x) for x in pattern["hess"]),
        )
        if not _validate(problem, loaded, seed=int(key[:8], 16)):
            raise ValueError("wrong: its kernels disagree with the interpreted ones")
    except Exception as e:  # never used: deleted (and rebuilt where compiling is allowed)
        note(
            f"bad-{key}",
            f"redres: discarded the cached kernels {meta_path.name} ({e}); this build runs on CasADi's "
            "derivatives, and rr.compile_kernels(problem) (or compiled=True) rebuilds them",
        )
        _remove(meta_path, *([so] if so is not None else []))
        return None
    return loaded


def compile_kernels(
    problem: Problem, background: bool = False, force: bool = False, flags=None
) -> Path | subprocess.Popen | None:
    """Compile the problem's interval kernels into the cache, unless it has a valid entry.

    Later direct builds of any problem with the same fingerprint use the entry (any θ(t₀),
    stage-2 workers too). Measured on a shared 2-core machine: seconds for the paper's
    example, minutes for a 7-dof arm (see ``redres bench``).

    Args:
        problem: The problem.
        background: Compile in a separate low-priority process (``nice`` 10) and return at
            once; the entry appears atomically when it is done (the child's notes and errors go
            to ``compile.log`` in the cache directory).
        force: Compile even if a valid entry exists.
        flags: Compiler flags (part of the key).

    Returns:
        The library's path; the :class:`subprocess.Popen` of the background process; or None
        when no C compiler was found or compiling failed (with a one-line note).
    """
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
    try:
        if background:
            return _compile_in_background(problem, force, flags)
        if not force:
            found = load_kernels(problem, flags)
            if found is not None:
                return found.path
        return _compile(problem, cc, FLAGS if flags is None else tuple(flags))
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


def _compile_in_background(problem: Problem, force: bool, flags) -> subprocess.Popen:
    d = cache_dir()
    d.mkdir(parents=True, exist_ok=True)
    fd, job = tempfile.mkstemp(prefix="job-", suffix=".pickle", dir=d)
    with os.fdopen(fd, "wb") as fh:
        pickle.dump({"problem": problem, "force": force, "flags": flags}, fh)
    with open(d / "compile.log", "a") as log:  # the child's notes and errors
        return subprocess.Popen(
            [sys.executable, "-c", _BACKGROUND_JOB, job],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            start_new_session=True,
        )


def _compile(problem: Problem, cc: str, flags: tuple) -> Path | None:
    material = _material(problem, flags)
    key = _key(material)
    d = cache_dir()
    d.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    kernels = kernel_functions(problem)  # ca.external finds adj1_kernel_v as kernel_v's derivative
    t_symbolic = time.perf_counter() - t0
    with tempfile.TemporaryDirectory(prefix="build-", dir=d) as tmp:
        cg = ca.CodeGenerator("kernels.c", {"with_header": False})
        for k in kernels:
            cg.add(k)
        src = Path(cg.generate(tmp + os.sep))
        part = Path(tmp) / "kernels.so"
        t1, cpu1 = time.perf_counter(), _children_cpu()
        done = subprocess.run([cc, *flags, str(src), "-o", str(part), "-lm"], capture_output=True, text=True)
        t_compile, cpu_compile = time.perf_counter() - t1, _children_cpu() - cpu1
        if done.returncode != 0:
            err = done.stderr.strip().splitlines()[-1:] or ["no message"]
            note(
                f"cc-{key}",
                f"redres: compiling the kernels with {cc} failed ({err[0][:120]}): the direct method runs "
                "interpreted",
            )
            return None
        sha = _sha256(part)
        so = d / f"{key}-{sha[:12]}.so"
        staged = Path(tmp) / so.name  # loaded under its final name's basename, checked, then moved
        os.replace(part, staged)
        rng = np.random.default_rng(0)
        for k in kernels:
            e = ca.external(k.name(), str(staged))
            args = [rng.uniform(-1, 1, k.sparsity_in(i).shape) for i in range(k.n_in())]
            if not all(_close(a, b, 1e-9) for a, b in zip(k.call(args), e.call(args), strict=True)):
                note(
                    f"cc-{key}",
                    f"redres: the compiled {k.name()} disagrees with the interpreted one, not cached",
                )
                return None
        os.replace(staged, so)  # atomic; a library is never written into once it has a name
    meta = {
        "material": material,
        "sparsity": _patterns(problem),
        "so": so.name,
        "sha256": sha,
        "compiler": cc,
        "symbolic_s": round(t_symbolic, 2),
        "compile_s": round(t_compile, 2),
        "compile_cpu_s": round(cpu_compile, 2),
        "instructions": {k.name(): k.n_instructions() for k in kernels},
        "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
        "problem": f"{problem.robot!r}, {problem.task!r}, N={problem.N}",
    }
    fd, tmp_meta = tempfile.mkstemp(prefix="meta-", suffix=".json", dir=d)
    with os.fdopen(fd, "w") as fh:
        json.dump(meta, fh, indent=1)
    os.chmod(tmp_meta, 0o644)
    os.replace(tmp_meta, d / f"{key}.json")
    for old in d.glob(f"{key}-*.so"):  # an earlier library of this key (a process may still map it)
        if old != so:
            _remove(old)
    for tmp in d.glob("build-*"):  # left by compiles that were killed, a day ago or more
        if time.time() - tmp.stat().st_mtime > 86400:
            shutil.rmtree(tmp, ignore_errors=True)
    return so


def kernels_for(problem: Problem, compiled: bool | None = None) -> Kernels | None:
    """The kernels a direct build uses in mode ``compiled`` (see the module docstring), or None."""
    mode = resolve_mode(compiled)
    if mode is False:
        return None
    found = load_kernels(problem)
    if found is not None or mode is None:
        return found
    return None if compile_kernels(problem) is None else load_kernels(problem)


# -- the NLP's derivatives from the kernels --------------------------------------------------------
def _scatter(
    nrow: int, ncol: int, rows, cols, src=None, n_in: int | None = None
) -> tuple[ca.Sparsity, ca.DM]:
    """The sparsity of the entries (rows[i], cols[i]) and the 0/1 matrix A that maps a vector v of
    n_in values to its nonzeros: entry i takes v[src[i]] (default src = 0, 1, ...); duplicate
    entries are summed."""
    rows, cols = np.asarray(rows, int).ravel(), np.asarray(cols, int).ravel()
    src = np.arange(rows.size) if src is None else np.asarray(src, int).ravel()
    sp, nz = ca.Sparsity.triplet(nrow, ncol, rows.tolist(), cols.tolist(), True)  # entry -> its nonzero
    n_in = rows.size if n_in is None else n_in
    return sp, ca.DM(ca.Sparsity.triplet(sp.nnz(), n_in, nz, src.tolist()), 1.0)


def kernel_nlp(
    problem: Problem, kernels: Kernels, TH, TE, V, f_rest, g_rest: list, threads: int = 1
) -> tuple:
    """The direct NLP's objective, constraints and derivatives (nlpsol options), from the kernels.

    The NLP is the one :mod:`redres.direct` builds: variables w = (vec θ, θ_{n+1}, vec V), the
    objective Σ_k f_k + ``f_rest`` and the constraints θ_{k+1} − F_k[:n] (all k), then
    θ_{n+1,k+1} − F_k[n] (all k), then ``g_rest``.

    Args:
        problem: The problem.
        kernels: Its kernels (:func:`load_kernels`).
        TH, TE, V: The MX symbols of θ (n, N+1), θ_{n+1} (1, N+1) and V (n − m, N+1).
        f_rest: The objective's terms outside the intervals (D), MX scalar.
        g_rest: The constraint groups after the shooting rows, MX column vectors.
        threads: Threads evaluating the Jacobian rows and the Hessian products (1: serially).

    Returns:
        ``(f, g, options)``: the objective and constraints (MX, for the nlp dict) and the
        nlpsol options ``grad_f``, ``jac_g`` and ``hess_lag``.
    """
    n, r, nz = _sizes(problem)
    N = problem.N
    w = ca.veccat(TH, TE, V)
    nw = int(w.numel())
    p = ca.MX.sym("p", 0)
    tk = ca.DM(problem.t[:-1]).T
    Z = ca.vertcat(TH[:, :-1], TE[:, :-1], V[:, :-1], V[:, 1:])  # z_k in column k
    k = np.arange(N)
    off_e, off_v = n * (N + 1), n * (N + 1) + N + 1
    idx = np.vstack(  # index in w of each entry of z_k, (nz, N); increasing down each column
        [k * n + i for i in range(n)]
        + [off_e + k]
        + [off_v + k * r + j for j in range(r)]
        + [off_v + (k + 1) * r + j for j in range(r)]
    )
    row = np.vstack([k * n + i for i in range(n)] + [n * N + k])  # row in g of F_k[i], (n+1, N)
    nxt = np.vstack([idx[:n] + n, idx[n : n + 1] + 1])  # index in w of θ_{k+1}, θ_{n+1,k+1}
    n_shoot = (n + 1) * N
    rest = ca.vertcat(*g_rest) if g_rest else ca.MX(0, 1)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_shoot + int(rest.numel()))

    fV, FV = kernels.v.map(N, "serial")(Z, tk)
    f = ca.sum2(fV) + f_rest
    g = ca.vertcat(ca.vec(TH[:, 1:] - FV[:n, :]), ca.vec(TE[:, 1:] - FV[n, :]), rest)

    def mapped(times: int, *args):  # the reverse kernel or the Hessian product, each interval `times` times
        cols = np.repeat(k, times).tolist()
        return [a[:, cols] if isinstance(a, ca.MX) and a.size2() == N else a for a in args]

    # gradient: the reverse kernel with seeds (1, 0)
    P = np.array(kernels.adj.sparsity_out(0).row(), int)  # its structural nonzeros
    gK = kernels.adj.map(N, "serial")(Z, tk, fV, FV, 1.0, ca.DM.zeros(n + 1, 1))[0]
    sp, A = _scatter(nw, 1, idx[P, :].T, np.zeros(P.size * N))
    grad = ca.MX(sp, ca.mtimes(A, gK.nz[:])) + ca.gradient(f_rest, w)

    # constraint Jacobian: row i of ∂F_k/∂z from seeds (0, e_i); g = θ_{k+1} − F_k
    seeds = ca.DM(np.tile(np.eye(n + 1), N))
    t_rep = ca.DM(np.repeat(problem.t[:-1], n + 1)).T
    par = ("thread", threads) if threads > 1 else ("serial",)
    JA = kernels.adj.map(N * (n + 1), *par)(*mapped(n + 1, Z, t_rep, fV, FV), 0.0, seeds)[0]
    K, i_row = np.repeat(k, n + 1), np.tile(np.arange(n + 1), N)  # the interval and row of each column
    Kq, Iq, Pq = np.repeat(K, P.size), np.repeat(i_row, P.size), np.tile(P, K.size)  # each nonzero of JA
    structural = np.zeros((n + 1, nz), bool)
    structural[kernels.jac_pattern] = True
    keep = np.flatnonzero(structural[Iq, Pq])  # CasADi's pattern: no explicit zeros
    sp, A = _scatter(n_shoot, nw, row[Iq[keep], Kq[keep]], idx[Pq[keep], Kq[keep]], keep, Pq.size)
    lin = ca.DM(ca.Sparsity.triplet(n_shoot, nw, row.T.ravel().tolist(), nxt.T.ravel().tolist()), 1.0)
    jac = ca.vertcat(lin - ca.MX(sp, ca.mtimes(A, JA.nz[:])), ca.jacobian(rest, w))

    # Hessian of the Lagrangian: column j of block k is kernel_hv at z_k times e_j; its upper
    # triangle (rows <= j) lands in the upper triangle of the NLP's (idx increases in z)
    mu = -ca.vertcat(ca.reshape(lam_g[: n * N], n, N), ca.reshape(lam_g[n * N : n_shoot], 1, N))
    Ph = np.array(kernels.hv.sparsity_out(0).row(), int)
    dirs = ca.DM(np.tile(np.eye(nz), N))
    Zh, th, muh = mapped(nz, Z, ca.DM(np.repeat(problem.t[:-1], nz)).T, mu)
    HV = kernels.hv.map(N * nz, *par)(Zh, th, muh, lam_f, dirs)
    K, J = np.repeat(k, nz), np.tile(np.arange(nz), N)  # the interval and the direction of each column
    Kq, Jq, Rq = np.repeat(K, Ph.size), np.repeat(J, Ph.size), np.tile(Ph, K.size)  # each nonzero
    structural = np.zeros((nz, nz), bool)
    structural[kernels.hess_pattern] = True
    upper = np.flatnonzero(structural[Rq, Jq])  # the upper triangle, CasADi's pattern
    sp, A = _scatter(nw, nw, idx[Rq[upper], Kq[upper]], idx[Jq[upper], Kq[upper]], upper, Rq.size)
    hess = ca.MX(sp, ca.mtimes(A, HV.nz[:]))
    L_rest = lam_f * f_rest + ca.dot(lam_g[n_shoot:], rest)
    hess = hess + ca.triu(ca.hessian(L_rest, w)[0])
    return (
        f,
        g,
        {
            "grad_f": ca.Function("grad_f", [w, p], [f, grad], ["x", "p"], ["f", "grad"]),
            "jac_g": ca.Function("jac_g", [w, p], [g, jac], ["x", "p"], ["g", "jac"]),
            "hess_lag": ca.Function(
                "hess_lag", [w, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["hess"]
            ),
        },
    )


#: The child process of a background compile (``python -c``: ``-m`` would import this module twice).
_BACKGROUND_JOB = "import sys; from redres.solvers.kernel_cache import _main; sys.exit(_main(sys.argv[1:]))"


def _main(argv: list[str]) -> int:
    """The background job: compile the kernels of the pickled problem in file ``argv[0]``."""
    job = Path(argv[0])
    try:
        spec = pickle.loads(job.read_bytes())
    finally:
        _remove(job)
    try:
        os.nice(10)
    except OSError:
        pass
    return 0 if compile_kernels(spec["problem"], force=spec["force"], flags=spec["flags"]) else 1
