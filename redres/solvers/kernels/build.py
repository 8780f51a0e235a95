r"""The compiled interval kernels of the direct method: what they are, and how an entry is made.

Everything IPOPT asks of the multiple-shooting NLP (:mod:`redres.solvers.direct`) is, interval
by interval, a function of the inputs of the model's ``step`` (:func:`step_layout`): z_k, every
input but the time stacked in ``step``'s order (today θ_k, θ_{n+1,k}, v_k, v_{k+1}), and the
interval's start time t_k. Three small kernels cover it:

- ``kernel_v``: ``step``'s running cost c_k (summed into the objective) and its next states
  F_k (the outputs named ``*_next``, stacked);
- ``adj1_kernel_v``: its reverse derivative σᵀ∇c_k + (∂F_k/∂z)ᵀμ for seeds (σ, μ): the gradient
  with σ = 1, the rows of ∂F_k/∂z with (0, e_i);
- ``kernel_hv``: ∇²_z(σ Σc_k + μᵀF_k) d, a Hessian-vector product (forward over reverse); the
  Hessian block is its product with the unit vectors.

Three small kernels rather than one fused Hessian: gcc compiles small C functions in seconds,
while one function of a few hundred thousand instructions took it many minutes and gigabytes
(compile times and kernel speeds: ``redres bench --only speed``).

:func:`compile_entry` writes them as C (CasADi's code generator), compiles them into one shared
library with the system's C compiler under a time limit (:func:`compile_timeout`; a compiler
still running then is killed with its children) in a session of its own, under a watchdog that
kills it when the redres process dies (:func:`run_compiler`; the ``build-*`` folders of compiles
whose process is gone are removed when the next compile starts, :func:`remove_stale_builds`),
checks the library against the interpreted kernels at random arguments, and stores it with the
model's Functions (serialized, so that a process finding the entry builds nothing symbolic; the
samplers and the verdict's measures compiled into the library too,
:mod:`~redres.solvers.kernels.model_entry`) and
reference points (the kernels' values there, checked when the entry is loaded) in the cache
(:mod:`redres.solvers.kernels.store`).
"""

from __future__ import annotations

import hashlib
import json
import os
import resource
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

from ...exceptions import InvalidOptionError
from .model_entry import model_blob, verdict_functions
from .store import entry_key, key_material, note, trusted_dir, write_entry

if TYPE_CHECKING:
    from ...model.problem import Problem

__all__ = [
    "COMPILE_SECONDS_PER_INSTRUCTION",
    "COMPILE_TIMEOUT",
    "FLAGS",
    "INTERPRETED_SECONDS_PER_INSTRUCTION",
    "KERNEL_NAMES",
    "MAX_KERNEL_SIZE",
    "OWNER_FILE",
    "QUICK_COMPILE_SECONDS_PER_INSTRUCTION",
    "QUICK_FLAGS",
    "WATCHDOG",
    "Layout",
    "claim_build_folder",
    "close",
    "compile_entry",
    "compile_timeout",
    "find_compiler",
    "kernel_functions",
    "reference_points",
    "remove_stale_builds",
    "run_compiler",
    "step_layout",
]

#: Compiler flags (part of the key): -O1 makes the kernels about twice as fast as -O0 for a compile
#: several times longer; -O2 compiles longer still for kernels no faster.
FLAGS = ("-O1", "-fPIC", "-shared")

#: Compiler flags of the quick entry a long solve compiles before it starts (part of the key):
#: -O0 compiles 4–5× faster than :data:`FLAGS` for kernels about half as fast.
QUICK_FLAGS = ("-O0", "-fPIC", "-shared")

#: Largest ``step`` (in CasADi instructions) whose kernels are compiled (``kernel_hv`` is about 8×
#: as large): beyond it a compile would take minutes.
MAX_KERNEL_SIZE = 30_000

#: Seconds of gcc -O1 per instruction of ``step``: the estimate of a compile's time.
COMPILE_SECONDS_PER_INSTRUCTION = 3e-3
#: The same at :data:`QUICK_FLAGS` (-O0): 6.9e-4 measured on a 6-dof arm's step of 5,195
#: instructions without pairs (3.6 s), 9.3e-4 on one of 24,620 with 13 capsule pairs (22.9 s), a
#: 2-core machine with one core busy.
QUICK_COMPILE_SECONDS_PER_INSTRUCTION = 8e-4
#: Seconds of one IPOPT iteration per interval and instruction of ``step`` on CasADi's interpreted
#: derivatives (every core of a 2-core machine), on steps without volume pairs: 7.5e-7 on the
#: Panda's pose path past a box screened to none (7,429 instructions, N = 90, 0.5 s per
#: iteration), 6.7e-7 on its closed square (N = 300, 1.5 s). A step with many pairs costs less
#: per instruction (2.7e-7 on a Kinova cell's 56,232 with 19 pairs, N = 186, 2.8 s).
INTERPRETED_SECONDS_PER_INSTRUCTION = 7e-7

#: Default time limit [s] of one compile (``$REDRES_COMPILE_TIMEOUT`` sets it): a few times the
#: longest compile of the examples on a loaded machine.
COMPILE_TIMEOUT = 300.0

#: The kernels' names, in the order they are compiled and loaded.
KERNEL_NAMES = ("kernel_v", "adj1_kernel_v", "kernel_hv")


class Layout(NamedTuple):
    """How the kernels see ``step``: z is every input but ``t`` stacked, F the ``*_next`` outputs.

    Attributes:
        inputs: (name, size) of the inputs stacked into z, in ``step``'s order.
        states: (name, size) of the outputs stacked into F (each ``<state>_next``), in order.
        cost: The size of the output ``cost`` (the running cost's terms, summed in the objective).
    """

    inputs: tuple[tuple[str, int], ...]
    states: tuple[tuple[str, int], ...]
    cost: int

    @property
    def nz(self) -> int:
        """The number of entries of z."""
        return sum(s for _, s in self.inputs)

    @property
    def nF(self) -> int:
        """The number of entries of F."""
        return sum(s for _, s in self.states)


def step_layout(step: ca.Function) -> Layout:
    """The :class:`Layout` of a model's ``step``, read from its input and output names and sizes.

    Raises:
        ValueError: ``step`` has no scalar input ``t``, no output ``cost`` or no ``*_next`` output.
    """
    names_in, names_out = step.name_in(), step.name_out()
    if "t" not in names_in or step.numel_in(names_in.index("t")) != 1 or "cost" not in names_out:
        raise ValueError(f"step needs a scalar input 't' and an output 'cost', has {names_in} -> {names_out}")
    states = tuple((nm, step.numel_out(i)) for i, nm in enumerate(names_out) if nm.endswith("_next"))
    if not states:
        raise ValueError(f"step has no output '<state>_next': {names_out}")
    return Layout(
        tuple((nm, step.numel_in(i)) for i, nm in enumerate(names_in) if nm != "t"),
        states,
        step.numel_out(names_out.index("cost")),
    )


def _symbolic(problem: Problem) -> tuple:
    """z, t, the step's cost and next states F at (z, t), and its layout."""
    step = problem.model.step
    lay = step_layout(step)
    z, t = ca.SX.sym("z", lay.nz), ca.SX.sym("t")
    ends = np.cumsum([s for _, s in lay.inputs])
    args = {nm: z[int(end - size) : int(end)] for (nm, size), end in zip(lay.inputs, ends, strict=True)}
    out = step.call(args | {"t": t})
    return z, t, out["cost"], ca.vertcat(*[out[nm] for nm, _ in lay.states]), lay


def kernel_functions(problem: Problem) -> tuple[tuple[ca.Function, ...], dict]:
    """The interval kernels (:data:`KERNEL_NAMES`) as interpreted SX Functions, exactly as compiled,
    and the structural nonzeros of ∂F_k/∂z and of the upper Hessian block (CasADi's).

    The NLP on the kernels uses exactly these patterns, so that IPOPT sees the interpreted NLP's
    sparsity (its linear solver then orders and pivots the same way). About a second for a 7-dof
    arm; loading a cached entry never builds them.
    """
    z, t, cost, F, lay = _symbolic(problem)
    d, mu, sigma = ca.SX.sym("d", lay.nz), ca.SX.sym("mu", lay.nF), ca.SX.sym("sigma")
    opts = {"cse": True}
    kv = ca.Function("kernel_v", [z, t], [cost, F], ["z", "t"], ["cost", "F"], opts)
    L = sigma * ca.sum1(cost) + ca.dot(mu, F)
    grad = ca.gradient(L, z)
    names = ["z", "t", "mu", "sigma", "d"]
    khv = ca.Function("kernel_hv", [z, t, mu, sigma, d], [ca.jtimes(grad, z, d)], names, ["Hd"], opts)
    jac, hess = ca.jacobian_sparsity(F, z), ca.triu(ca.jacobian_sparsity(grad, z))
    patterns = {
        "jac": [list(jac.get_triplet()[0]), list(jac.get_triplet()[1])],
        "hess": [list(hess.get_triplet()[0]), list(hess.get_triplet()[1])],
    }
    return (kv, kv.reverse(1), khv), patterns


def reference_points(problem: Problem, kernels: tuple[ca.Function, ...], seed: int) -> list[dict]:
    """The kernels' inputs and outputs at random points where ``step`` is finite: what a loaded
    library must reproduce (to 1e-9). One point near ``problem.theta0`` with small controls (a
    typical motion) and two far from it with large ones, each the first of its draws with the
    most terms active (where the limits and penalties act, so that kernels that differ only in
    their penalties differ at the points whatever the seed)."""
    kv = kernels[0]
    lay = step_layout(problem.model.step)
    rng = np.random.default_rng(seed)
    base = rng.uniform(-1.0, 1.0, problem.n) if problem.theta0 is None else np.asarray(problem.theta0)
    points = []
    draws = ((True, 0.05, 0.3), (False, np.pi, 3.0), (False, np.pi, 3.0))  # (near, spread, control)
    for near, spread, control in draws:
        found: list[tuple[int, np.ndarray, float, np.ndarray, np.ndarray]] = []
        for _ in range(20):
            parts = [
                base + rng.uniform(-spread, spread, size)
                if nm == "theta"
                else rng.uniform(-control, control, size)
                for nm, size in lay.inputs
            ]
            z_, t_ = np.concatenate(parts), float(rng.uniform(problem.t0, problem.tf - problem.h))
            c_, F_ = (np.array(x, float).ravel() for x in kv(z_, t_))
            if np.all(np.isfinite(c_)) and np.all(np.isfinite(F_)):
                found.append((_active(lay, z_, c_, F_), z_, t_, c_, F_))
                if near or found[-1][0] == _active_max(lay):
                    break
        if not found:  # nothing finite: the last draw, as it is
            found.append((0, z_, t_, c_, F_))
        _, z, t, cost, F = max(found, key=lambda f: f[0])  # the first with the most terms active
        mu, sigma, d = rng.uniform(-1, 1, lay.nF), float(rng.uniform(0.5, 1.5)), rng.normal(size=lay.nz)
        args: dict[str, list[np.ndarray | float]] = {
            "kernel_v": [z, t],
            "adj1_kernel_v": [z, t, cost, F, rng.uniform(0.5, 1.5, lay.cost), mu],
            "kernel_hv": [z, t, mu, sigma, d],
        }
        points.append(
            {
                k.name(): {
                    "args": [np.atleast_1d(np.asarray(x, float)).tolist() for x in args[k.name()]],
                    "values": [np.array(v, float).ravel().tolist() for v in k.call(args[k.name()])],
                }
                for k in kernels
            }
        )
    return points


def _active(lay: Layout, z: np.ndarray, cost: np.ndarray, F: np.ndarray) -> int:
    """How many terms act at a reference point: nonzero running-cost terms and states that change
    over the interval (the penalty state only grows where a limit is passed): kernels that differ
    only in a penalty must differ at the far points."""
    at = dict(
        zip(
            [nm for nm, _ in lay.inputs], np.split(z, np.cumsum([s for _, s in lay.inputs])[:-1]), strict=True
        )
    )
    parts = np.split(F, np.cumsum([s for _, s in lay.states])[:-1])
    changed = [
        np.count_nonzero(part - at[nm.removesuffix("_next")])
        for (nm, _), part in zip(lay.states, parts, strict=True)
        if nm.removesuffix("_next") in at
    ]
    return int(np.count_nonzero(cost) + sum(changed))


def _active_max(lay: Layout) -> int:
    """The most terms :func:`_active` can count."""
    return lay.cost + lay.nF


def close(a, b, rtol: float) -> bool:
    """Finite and equal to ``rtol`` relative to the larger magnitude (plus 1)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = 1.0 + max(np.abs(a).max(initial=0.0), np.abs(b).max(initial=0.0))
    finite = np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    return bool(finite and a.shape == b.shape and np.abs(a - b).max(initial=0.0) <= rtol * scale)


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


def compile_timeout() -> float:
    """The time limit [s] of one compile: ``$REDRES_COMPILE_TIMEOUT`` if set, else :data:`COMPILE_TIMEOUT`."""
    env = os.environ.get("REDRES_COMPILE_TIMEOUT", "").strip()
    if not env:
        return COMPILE_TIMEOUT
    try:
        value = float(env)
    except ValueError:
        value = float("nan")
    if not (np.isfinite(value) and value > 0):
        raise InvalidOptionError(f"$REDRES_COMPILE_TIMEOUT must be a number of seconds > 0, got {env!r}")
    return value


#: The compiler's watchdog (a small Python process, the compiler's parent, in the compiler's
#: session): it kills the session (the compiler with its cc1, as, ld) as soon as the redres
#: process that started it is gone, killed with SIGKILL too (Linux: a parent-death signal at
#: once; elsewhere within a quarter of a second), and exits with the compiler's return code.
WATCHDOG = r"""
import os, signal, subprocess, sys
parent = int(sys.argv[1])
def stop(*_):
    os.killpg(0, signal.SIGKILL)
signal.signal(signal.SIGTERM, stop)
try:
    import ctypes
    ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG
except Exception:
    pass
if os.getppid() != parent:
    stop()
child = subprocess.Popen(sys.argv[2:])
while True:
    try:
        code = child.wait(timeout=0.25)
        break
    except subprocess.TimeoutExpired:
        if os.getppid() != parent:
            stop()
sys.exit(code if code >= 0 else 128 - code)
"""


def run_compiler(cmd: list[str], timeout: float) -> tuple[int | None, str]:
    """Run a compiler command in a session (process group) of its own, under a watchdog that kills
    it when this process dies (:data:`WATCHDOG`; POSIX); ``(return code, stderr)``, or
    ``(None, "")`` when it ran out of time and was killed with its children (the compiler's cc1,
    as, ld)."""
    if os.name == "posix" and sys.executable:
        cmd = [sys.executable, "-I", "-S", "-c", WATCHDOG, str(os.getpid()), *cmd]
    proc = subprocess.Popen(
        cmd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True,
    )  # fmt: skip
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill(proc)
        return None, ""
    except BaseException:  # Ctrl-C: never leave a compiler running
        _kill(proc)
        raise
    return proc.returncode, err


def _kill(proc: subprocess.Popen) -> None:
    """Kill a process started in a session of its own, with everything it started."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (OSError, AttributeError):  # gone already, or no process groups (Windows)
        proc.kill()
    proc.communicate()


#: The file in a compile's ``build-*`` folder that names its process: ``<host> <pid> <start>``.
OWNER_FILE = "owner"


def _process_start(pid: int) -> str:
    """The start time of process ``pid`` (clock ticks since boot, from /proc), or "" unknown."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return ""


def claim_build_folder(build: Path) -> None:
    """Write the owner file of this process's ``build-*`` folder."""
    pid = os.getpid()
    (build / OWNER_FILE).write_text(f"{socket.gethostname()} {pid} {_process_start(pid)}\n")


def _alive(owner: str) -> bool | None:
    """Whether the process an owner file names still runs (None: another host's, unknown)."""
    try:
        host, pid_text, *start = owner.split()
        pid = int(pid_text)
    except ValueError:
        return False
    if host != socket.gethostname():
        return None
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process: alive, not ours
        return True
    return not start or not _process_start(pid) or _process_start(pid) == start[0]


def remove_stale_builds(folder: Path) -> list[Path]:
    """Remove the ``build-*`` folders of compiles that are no longer running (their process is
    gone: killed, a SIGKILL too), before a compile starts.

    A folder whose owner file (:data:`OWNER_FILE`) names a process of this host that is gone is
    removed at once; one without an owner file once it is older than the compile's time limit
    plus a minute; another host's (a shared cache) after a day.

    Returns:
        The folders removed.
    """
    removed = []
    now = time.time()
    for build in folder.glob("build-*"):
        try:
            age = now - build.stat().st_mtime
            owner = (build / OWNER_FILE).read_text()
        except FileNotFoundError:
            owner = None
        except OSError:
            continue
        alive = None if owner is None else _alive(owner)
        stale = (
            alive is False
            or (owner is None and age > compile_timeout() + 60)
            or (alive is None and owner is not None and age > 86400)
        )
        if stale and build.is_dir() and not build.is_symlink():
            shutil.rmtree(build, ignore_errors=True)
            removed.append(build)
    return removed


def compile_entry(problem: Problem, cc: str, flags: tuple) -> Path | None:
    """Compile the problem's kernels with ``cc`` and store them, with its model, as a cache entry.

    Returns:
        The library's path, or None (with a one-line note) when the cache folder is not this
        user's, the compiler failed or ran out of time, or the library disagrees with the
        interpreted kernels.
    """
    folder = trusted_dir(create=True)
    if folder is None:
        return None
    material = key_material(problem, flags)
    key = entry_key(material)
    t0 = time.perf_counter()
    kernels, patterns = kernel_functions(problem)  # ca.external finds adj1_kernel_v as kernel_v's derivative
    t_symbolic = time.perf_counter() - t0
    blob = model_blob(problem)  # builds the verdict's Functions, compiled with the kernels below
    verdict = {} if blob is None else verdict_functions(problem, kernels)
    remove_stale_builds(folder)
    with tempfile.TemporaryDirectory(prefix="build-", dir=folder) as tmp:
        claim_build_folder(Path(tmp))
        staged, t_compile, cpu = _build_library((*kernels, *verdict.values()), Path(tmp), key, cc, flags)
        if staged is None:
            return None
        meta = {
            "material": material,
            "layout": step_layout(problem.model.step)._asdict(),
            "step": {"in": problem.model.step.name_in(), "out": problem.model.step.name_out()},
            "sparsity": patterns,
            "reference": reference_points(problem, kernels, seed=int(key[:8], 16)),
            "model": None if blob is None else blob[1],
            "compiler": cc,
            "symbolic_s": round(t_symbolic, 2),
            "compile_s": round(t_compile, 2),
            "compile_cpu_s": round(cpu, 2),
            "instructions": {k.name(): k.n_instructions() for k in (*kernels, *verdict.values())},
            "compiled_memo": [{"key": list(k), "symbol": f.name()} for k, f in verdict.items()],
            "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
            "problem": f"{problem.robot!r}, {problem.task!r}, N={problem.N}",
        }
        files: dict[str, tuple[str, Path | bytes]] = {"so": (".so", staged)}
        if blob is not None:
            files["model"] = (".model", blob[0])
        meta_path = write_entry(folder, key, meta, files)
    return meta_path.parent / json.loads(meta_path.read_text())["files"]["so"]["name"]


def _build_library(kernels, tmp: Path, key: str, cc: str, flags: tuple) -> tuple[Path | None, float, float]:
    """C code of the kernels compiled in ``tmp`` and checked at random arguments: (the library under
    its final name, seconds, compiler CPU seconds), or (None, ...) with a one-line note."""
    cg = ca.CodeGenerator("kernels.c", {"with_header": False})
    for k in kernels:
        cg.add(k)
    src = Path(cg.generate(str(tmp) + os.sep))
    part = tmp / "kernels.so"
    limit = compile_timeout()
    t1, cpu1 = time.perf_counter(), _children_cpu()
    code, err = run_compiler([cc, *flags, str(src), "-o", str(part), "-lm"], limit)
    t_compile, cpu = time.perf_counter() - t1, _children_cpu() - cpu1
    if code is None:
        note(
            f"timeout-{key}",
            f"redres: compiling the kernels with {cc} took longer than {limit:g} s (the limit, "
            "$REDRES_COMPILE_TIMEOUT) and was stopped: the direct method runs interpreted",
        )
        return None, t_compile, cpu
    if code != 0:
        line = err.strip().splitlines()[-1:] or ["no message"]
        note(
            f"cc-{key}",
            f"redres: compiling the kernels with {cc} failed ({line[0][:120]}): the direct method runs "
            "interpreted",
        )
        return None, t_compile, cpu
    sha = hashlib.sha256(part.read_bytes()).hexdigest()
    staged = tmp / f"{key}-{sha[:12]}.so"  # loaded under its final name's basename, checked, then moved
    os.replace(part, staged)
    rng = np.random.default_rng(0)
    for k in kernels:
        e = ca.external(k.name(), str(staged))
        args = [rng.uniform(-1, 1, k.sparsity_in(i).shape) for i in range(k.n_in())]
        if not all(close(a, b, 1e-9) for a, b in zip(k.call(args), e.call(args), strict=True)):
            note(
                f"cc-{key}", f"redres: the compiled {k.name()} disagrees with the interpreted one: not cached"
            )
            return None, t_compile, cpu
    return staged, t_compile, cpu


def _children_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime
