r"""Compiled interval kernels of the direct method, kept in an on-disk cache (issue 15).

Every derivative IPOPT asks of the multiple-shooting NLP (:mod:`redres.direct`) is a sum over
the N intervals of one small function of that interval's variables
z_k = (θ_k, θ_{n+1,k}, v_k, v_{k+1}) (n + 1 + 2(n − m) numbers) and its start time t_k:

- ``kernel_v``: f_k, the running cost integrated over the interval, and F_k = (θ_{k+1},
  θ_{n+1,k+1}) by the model's ``step`` (with its reverse derivative ``adj1_kernel_v``);
- ``kernel_f``: f_k and ∇_z f_k;
- ``kernel_g``: F_k and ∂F_k/∂z;
- ``kernel_h``: the upper triangle of ∇²_z(σ f_k + μᵀF_k).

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
  solve on the interpreted path and compile nothing (compiling takes seconds for the paper's
  example and minutes for a 7-dof arm): call :func:`compile_kernels` once, e.g. in the
  background, and later builds (stage-2 workers too) find the entry;
- ``True``: use the entry, compiling it first (synchronously) if there is none;
- ``False``: the interpreted path only.

Without a C compiler (``$CC``, ``gcc``, ``cc`` or ``clang`` on the PATH) nothing is compiled and
the interpreted path is used, with a one-line note (a ``UserWarning``, once per process); cached
kernels are still used. Only ``constraints="penalty"`` without ``expand`` has kernels; other
builds are always interpreted.
"""

from __future__ import annotations

import hashlib
import json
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

from .exceptions import InvalidOptionError
from .kinematics import function_hash

if TYPE_CHECKING:
    from .problem import Problem

__all__ = [
    "FLAGS",
    "KERNEL_VERSION",
    "MAX_KERNEL_SIZE",
    "Kernels",
    "cache_dir",
    "compile_kernels",
    "entry_path",
    "find_compiler",
    "kernel_functions",
    "kernel_nlp",
    "kernels_for",
    "load_kernels",
    "resolve_mode",
]

#: The layout of the kernels (inputs, outputs, variable order); part of every cache key.
KERNEL_VERSION = "2"

#: Compiler flags (part of the key). -O1 against -O0, measured on panda_problem(): kernels 2.3× (Hessian)
#: to 6.6× (Jacobian) faster, compile 395 s against 74 s (on a loaded 2-core machine).
FLAGS = ("-O1", "-fPIC", "-shared")

#: Largest size estimate nz · (instructions of ``step``) of a problem whose kernels are compiled; the
#: Hessian kernel grows about 4.5 times that (panda_problem(): 16 · 5071 -> 323 006 instructions).
#: planar_problem(20) (57 · 62 926) is far beyond: its C would take hours to compile.
MAX_KERNEL_SIZE = 400_000

_NAMES = ("kernel_v", "kernel_f", "kernel_g", "kernel_h")
_noted: set[str] = set()
_step_hashes: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_lock = threading.Lock()


class Kernels(NamedTuple):
    """The loaded kernels of one problem.

    Attributes:
        v: ``(z (nz,), t) -> (f_k, F_k (n+1,))``, differentiable once (reverse mode).
        f: ``(z (nz,), t) -> (f_k, grad (nz,))``.
        g: ``(z, t) -> (F_k (n+1,), dF/dz (n+1, nz))``.
        h: ``(z, t, mu (n+1,), sigma) -> triu Hessian (nz, nz)``.
        path: The shared library they were loaded from.
    """

    v: ca.Function
    f: ca.Function
    g: ca.Function
    h: ca.Function
    path: Path


def cache_dir() -> Path:
    """The cache directory: ``$REDRES_CACHE``, else ``$XDG_CACHE_HOME/redres``, else ``~/.cache/redres``."""
    root = os.environ.get("REDRES_CACHE")
    if not root:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "redres")
    return Path(root)


def find_compiler() -> str | None:
    """The C compiler: ``$CC`` if set and found, else ``gcc``, ``cc`` or ``clang`` on the PATH; or None."""
    for name in (os.environ.get("CC"), "gcc", "cc", "clang"):
        if name:
            path = shutil.which(name)
            if path:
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


def _note(key: str, message: str) -> None:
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

    Building ``kernel_h`` (a symbolic Hessian through the integrator) takes seconds for a 7-dof
    arm; loading a cached entry never builds them.
    """
    model = problem.model
    n, r, nz = _sizes(problem)
    z, t = ca.SX.sym("z", nz), ca.SX.sym("t")
    mu, sigma = ca.SX.sym("mu", n + 1), ca.SX.sym("sigma")
    th1, te1, cost = model.step(z[:n], z[n], z[n + 1 : n + 1 + r], z[n + 1 + r :], t)
    F, f = ca.vertcat(th1, te1), ca.sum1(cost)
    opts = {"cse": True}
    kv = ca.Function("kernel_v", [z, t], [f, F], ["z", "t"], ["f", "F"], opts)
    kf = ca.Function("kernel_f", [z, t], [f, ca.gradient(f, z)], ["z", "t"], ["f", "grad"], opts)
    kg = ca.Function("kernel_g", [z, t], [F, ca.jacobian(F, z)], ["z", "t"], ["F", "jac"], opts)
    H = ca.triu(ca.hessian(sigma * f + ca.dot(mu, F), z)[0])
    kh = ca.Function("kernel_h", [z, t, mu, sigma], [H], ["z", "t", "mu", "sigma"], ["hess"], opts)
    return kv, kf, kg, kh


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
        except FileNotFoundError:
            pass


def _close(a, b, rtol: float) -> bool:
    """Finite and equal to ``rtol`` relative to the larger magnitude (plus 1)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = 1.0 + max(np.abs(a).max(initial=0.0), np.abs(b).max(initial=0.0))
    finite = np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    return bool(finite and a.shape == b.shape and np.abs(a - b).max(initial=0.0) <= rtol * scale)


def _validate(problem: Problem, kernels: Kernels, seed: int) -> bool:
    """Whether loaded kernels are this problem's, checked at a random point.

    Values against the interpreted ``step`` (to 1e-9 relative); ∇f_k and ∂F_k/∂z against its
    central differences, the reverse derivative of ``kernel_v`` against them, and the Hessian
    against central differences of the loaded gradient and Jacobian (to 1e-5 relative). A
    kernel of another problem or model is off by far more.
    """
    kv, kf, kg, kh = kernels.v, kernels.f, kernels.g, kernels.h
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
    f1, grad = (np.array(x, float) for x in kf(z, t))
    F1, jac = (np.array(x, float) for x in kg(z, t))
    f2, F2 = (np.array(x, float) for x in kv(z, t))
    values = [(f1.ravel(), [f0]), (F1.ravel(), F0), (f2.ravel(), [f0]), (F2.ravel(), F0)]
    if not all(_close(a, b, 1e-9) for a, b in values):
        return False
    eps = 1e-6
    E = np.eye(nz) * eps
    fd_g, fd_J = np.zeros(nz), np.zeros((n + 1, nz))
    for j in range(nz):
        (fp, Fp), (fm, Fm) = ref(z + E[j], t), ref(z - E[j], t)
        fd_g[j], fd_J[:, j] = (fp - fm) / (2 * eps), (Fp - Fm) / (2 * eps)
    if not (_close(grad.ravel(), fd_g, 1e-5) and _close(jac, fd_J, 1e-5)):
        return False
    mu, sigma = rng.uniform(-1, 1, n + 1), float(rng.uniform(0.5, 1.5))
    adj = kv.reverse(1)(z, t, f2, F2, sigma, mu)[0]  # σ∇f_k + (∂F_k/∂z)ᵀμ
    if not _close(np.array(adj, float).ravel(), sigma * grad.ravel() + jac.T @ mu, 1e-9):
        return False

    def dL(zz):
        return sigma * np.array(kf(zz, t)[1], float).ravel() + np.array(kg(zz, t)[1], float).T @ mu

    fd_H = np.column_stack([(dL(z + E[j]) - dL(z - E[j])) / (2 * eps) for j in range(nz)])
    H = np.array(kh(z, t, mu, sigma), float)
    return _close(H + np.triu(H, 1).T, 0.5 * (fd_H + fd_H.T), 1e-5)


# -- the cache -----------------------------------------------------------------------------------
def entry_path(problem: Problem, flags=None) -> Path:
    """The metadata file of the problem's cache entry (it may not exist)."""
    return cache_dir() / f"{_key(_material(problem, flags))}.json"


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
        loaded = Kernels(*(ca.external(k, str(so)) for k in _NAMES), so)
        if not _validate(problem, loaded, seed=int(key[:8], 16)):
            raise ValueError("wrong: its kernels disagree with the interpreted ones")
    except Exception as e:  # never used: deleted (and rebuilt where compiling is allowed)
        _note(f"bad-{key}", f"redres: discarded the cached kernels {meta_path.name} ({e})")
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
    nz = _sizes(problem)[2]
    size = nz * problem.model.step.n_instructions()
    if size > MAX_KERNEL_SIZE:
        _note(
            f"too-large-{size}",
            f"redres: the interval kernels of this problem are too large to compile (nz · step = {nz} · "
            f"{size // nz} > {MAX_KERNEL_SIZE}): the direct method runs interpreted",
        )
        return None
    cc = find_compiler()
    if cc is None:
        _note(
            "no-compiler",
            "redres: no C compiler ($CC, gcc, cc, clang) found: the direct method runs interpreted",
        )
        return None
    if background:
        d = cache_dir()
        d.mkdir(parents=True, exist_ok=True)
        fd, job = tempfile.mkstemp(prefix="job-", suffix=".pickle", dir=d)
        with os.fdopen(fd, "wb") as fh:
            pickle.dump({"problem": problem, "force": force, "flags": flags}, fh)
        with open(d / "compile.log", "a") as log:  # the child's notes and errors
            return subprocess.Popen(
                [sys.executable, "-m", "redres._cache", job],
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=log,
                start_new_session=True,
            )
    if not force:
        found = load_kernels(problem, flags)
        if found is not None:
            return found.path
    return _compile(problem, cc, FLAGS if flags is None else tuple(flags))


def _compile(problem: Problem, cc: str, flags: tuple) -> Path | None:
    material = _material(problem, flags)
    key = _key(material)
    d = cache_dir()
    d.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    kernels = kernel_functions(problem)
    kernels = (*kernels, kernels[0].reverse(1))  # adj1_kernel_v: found by ca.external by its name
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
            _note(
                f"cc-{key}",
                f"redres: compiling the kernels failed ({err[0][:120]}): the direct method runs interpreted",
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
                _note(
                    f"cc-{key}",
                    f"redres: the compiled {k.name()} disagrees with the interpreted one, not cached",
                )
                return None
        os.replace(staged, so)  # atomic; a library is never written into once it has a name
    meta = {
        "material": material,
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
def _scatter(nrow: int, ncol: int, rows, cols) -> tuple[ca.Sparsity, ca.DM]:
    """The sparsity of the entries (rows[i], cols[i]) and the 0/1 matrix that maps one value per
    entry to that sparsity's nonzeros (duplicate entries are summed)."""
    rows, cols = np.asarray(rows, int).ravel(), np.asarray(cols, int).ravel()
    lin = cols * nrow + rows  # column-major: the order of CasADi's nonzeros
    keys = np.unique(lin)
    sp = ca.Sparsity.triplet(nrow, ncol, (keys % nrow).tolist(), (keys // nrow).tolist())
    nz = np.searchsorted(keys, lin)
    return sp, ca.DM(ca.Sparsity.triplet(len(keys), len(lin), nz.tolist(), list(range(len(lin)))), 1.0)


def kernel_nlp(problem: Problem, kernels: Kernels, TH, TE, V, f_rest, g_rest: list) -> tuple:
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

    Returns:
        ``(f, g, options)``: the objective and constraints (MX, for the nlp dict) and the
        nlpsol options ``grad_f``, ``jac_g`` and ``hess_lag``.
    """
    n, r, _ = _sizes(problem)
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
    f0 = ca.sum2(fV) + f_rest
    g0 = ca.vertcat(ca.vec(TH[:, 1:] - FV[:n, :]), ca.vec(TE[:, 1:] - FV[n, :]), rest)

    fK, gK = kernels.f.map(N, "serial")(Z, tk)
    sp, A = _scatter(nw, 1, idx.T, np.zeros(idx.size))
    f = ca.sum2(fK) + f_rest
    grad = ca.MX(sp, ca.mtimes(A, ca.vec(gK))) + ca.gradient(f_rest, w)

    FK, JK = kernels.g.map(N, "serial")(Z, tk)
    g = ca.vertcat(ca.vec(TH[:, 1:] - FK[:n, :]), ca.vec(TE[:, 1:] - FK[n, :]), rest)
    jr, jc = (np.array(a, int) for a in kernels.g.sparsity_out(1).get_triplet())
    sp, A = _scatter(n_shoot, nw, row[jr, :].T, idx[jc, :].T)  # nonzeros of JK: interval by interval
    lin = ca.DM(ca.Sparsity.triplet(n_shoot, nw, row.T.ravel().tolist(), nxt.T.ravel().tolist()), 1.0)
    jac = ca.vertcat(lin - ca.MX(sp, ca.mtimes(A, JK.nz[:])), ca.jacobian(rest, w))

    mu = -ca.vertcat(ca.reshape(lam_g[: n * N], n, N), ca.reshape(lam_g[n * N : n_shoot], 1, N))
    HK = kernels.h.map(N, "serial")(Z, tk, mu, lam_f)
    hr, hc = (np.array(a, int) for a in kernels.h.sparsity_out(0).get_triplet())
    sp, A = _scatter(nw, nw, idx[hr, :].T, idx[hc, :].T)  # upper triangle: idx increases in z
    L_rest = lam_f * f_rest + ca.dot(lam_g[n_shoot:], rest)
    hess = ca.MX(sp, ca.mtimes(A, HK.nz[:])) + ca.triu(ca.hessian(L_rest, w)[0])
    return (
        f0,
        g0,
        {
            "grad_f": ca.Function("grad_f", [w, p], [f, grad], ["x", "p"], ["f", "grad"]),
            "jac_g": ca.Function("jac_g", [w, p], [g, jac], ["x", "p"], ["g", "jac"]),
            "hess_lag": ca.Function(
                "hess_lag", [w, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"], ["hess"]
            ),
        },
    )


def _main(argv: list[str]) -> int:
    """``python -m redres._cache JOB``: compile the kernels of a pickled problem (background jobs)."""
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


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
