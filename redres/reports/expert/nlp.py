"""The expert peer's NLP (interpreted, or compiled whole once) and its solves."""

from __future__ import annotations

import json
import os
import subprocess
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ...drivers.convergence import richardson
from ...model.problem import Problem
from ...solvers.direct.backends.ipopt import DEFAULT_IPOPT
from .formulation import Spec, spec_of

__all__ = [
    "COMPILE_FLAGS",
    "START_TOLERANCE",
    "ExpertNLP",
    "build_expert",
    "expert_convergence",
    "expert_solve",
]

#: gcc flags of the compiled NLP (part of the key).
COMPILE_FLAGS = ("-O1", "-fPIC", "-shared")

#: Largest |x_d − f| (and orientation error) accepted at a start pose before the peer's own
#: projection [m, rad]; the problem's start pose is on the task to ~1e-13.
START_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class ExpertNLP:
    """The peer's NLP for one problem and grid.

    Attributes:
        spec: Its symbolic pieces.
        solver: The IPOPT ``nlpsol`` Function (interpreted, or loaded from the compiled library).
        lbg, ubg: Bounds of ``g`` (all equalities: zero).
        compiled: Whether ``solver`` runs the compiled library.
        library: The library's path (compiled only).
        build_time: Seconds spent building this object (the symbolic NLP and ``nlpsol``, or loading
            the library) in this process, code generation and compiling excluded.
        compile_time: Seconds spent generating and compiling the library in this process (0 when it
            was cached).
        compile_time_once: What compiling the library took when it was made (from its metadata).
    """

    spec: Spec
    solver: ca.Function
    lbg: np.ndarray
    ubg: np.ndarray
    compiled: bool
    library: Path | None
    build_time: float
    compile_time: float
    compile_time_once: float

    def pack(self, theta: np.ndarray, penalty_state: np.ndarray, u: np.ndarray) -> np.ndarray:
        """w from θ (N+1, n), θ_{n+1} (N+1,) and u (N, n) (the order of ``veccat(Θ, Θ_e, U)``)."""
        return np.concatenate(
            [np.asarray(theta).ravel(), np.asarray(penalty_state).ravel(), np.asarray(u).ravel()]
        )

    def unpack(self, w) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """θ (N+1, n), θ_{n+1} (N+1,) and u (N, n) of the variables w."""
        n, N = self.spec.n, self.spec.N
        w = np.asarray(w, float).ravel()
        a, b = n * (N + 1), n * (N + 1) + N + 1
        return w[:a].reshape(N + 1, n), w[a:b], w[b:].reshape(N, n)

    def bounds(self, theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(lbx, ubx)``: θ₀ fixed to ``theta0`` and θ_{n+1,0} = 0, everything else free."""
        n, N = self.spec.n, self.spec.N
        lo_th, hi_th = np.full((N + 1, n), -np.inf), np.full((N + 1, n), np.inf)
        lo_th[0] = hi_th[0] = theta0
        lo_e, hi_e = np.full(N + 1, -np.inf), np.full(N + 1, np.inf)
        lo_e[0] = hi_e[0] = 0.0
        free = np.full((N, n), np.inf)
        return self.pack(lo_th, lo_e, -free), self.pack(hi_th, hi_e, free)


_BUILT: dict[tuple, ExpertNLP] = {}


def _symbolic_nlp(spec: Spec) -> tuple[dict, np.ndarray]:
    """The MX NLP ``{"x", "f", "g"}`` (the SX step and node equalities mapped over the grid) and ``lbg``."""
    n, N = spec.n, spec.N
    TH = ca.MX.sym("theta", n, N + 1)
    TE = ca.MX.sym("penalty_state", 1, N + 1)
    U = ca.MX.sym("u", n, N)
    w = ca.veccat(TH, TE, U)  # column-major: θ_0, θ_1, ..., then θ_{n+1}, then u_0, u_1, ...
    t_start, t_end = ca.DM(spec.t[:-1]).T, ca.DM(spec.t[1:]).T
    th1, te1, cost = spec.step.map(N)(TH[:, :-1], TE[:, :-1], U, t_start)
    D, _ = spec.terminal(TH[:, -1], TE[:, -1], TH[:, 0])
    rows = [ca.vec(TH[:, 1:] - th1), ca.vec(TE[:, 1:] - te1)]
    if spec.formulation in ("chord", "chord+velocity"):  # e(θ_k, t_k) = 0, k = 1..N
        rows.append(ca.vec(spec.error.map(N)(TH[:, 1:], t_end)))
    if spec.formulation != "chord":  # J(θ_k)u_k = ẋ_d(t_k) (or 0 for "null"), k = 0..N−1
        rows.append(ca.vec(spec.velocity_error.map(N)(TH[:, :-1], U, t_start)))
    g = ca.vertcat(*rows)
    f = ca.sum2(ca.sum1(cost)) + D
    return {"x": w, "f": f, "g": g}, np.zeros(g.numel())


def build_expert(
    problem: Problem,
    N: int | None = None,
    *,
    compiled: bool = False,
    cache_dir: str | os.PathLike | None = None,
    formulation: str = "tracking",
    ipopt_options: dict | None = None,
) -> ExpertNLP:
    """Build (or load) the peer's NLP; one per problem numbers, N and mode is kept in the process.

    Args:
        problem: The redres Problem (its public numbers only are read; θ(t₀) is not part of the NLP).
        N: Control intervals; default ``problem.N``.
        compiled: Generate the whole NLP as C and compile it (``gcc -O1``) into ``cache_dir``, or load
            it from there when it is cached.
        cache_dir: Where compiled libraries live; default a fresh temporary directory (compiled
            every time).
        formulation: One of :data:`FORMULATIONS` (see the module docstring).
        ipopt_options: IPOPT options over :data:`~redres.solvers.direct.backends.ipopt.DEFAULT_IPOPT`.

    Returns:
        The :class:`ExpertNLP`.
    """
    t_start = time.perf_counter()
    spec = spec_of(problem, problem.N if N is None else N, formulation)
    opts = DEFAULT_IPOPT | dict(ipopt_options or {})
    memo = (
        spec.key,
        compiled,
        None if cache_dir is None else str(Path(cache_dir).resolve()),
        repr(sorted(opts.items())),
    )
    if memo in _BUILT:
        return _BUILT[memo]
    nlp_opts: dict[str, Any] = {"print_time": False, "ipopt": opts}
    lbg = None
    compile_time = compile_once = 0.0
    library = None
    if compiled:
        folder = Path(cache_dir) if cache_dir is not None else Path(tempfile.mkdtemp(prefix="expert_peer_"))
        folder.mkdir(parents=True, exist_ok=True)
        name = f"expert_{spec.key}"
        library, meta_path = folder / f"{name}.so", folder / f"{name}.json"
        if not (library.exists() and meta_path.exists()):
            t_c = time.perf_counter()
            nlp, lbg = _symbolic_nlp(spec)
            solver = ca.nlpsol(name, "ipopt", nlp, nlp_opts)
            build_sym = time.perf_counter() - t_c
            generate_s, gcc_s, size = _compile(solver, folder, name, library)
            compile_time = time.perf_counter() - t_c - build_sym
            meta = {
                "key": spec.key,
                "compile_s": compile_time,
                "generate_s": generate_s,
                "gcc_s": gcc_s,
                "source_bytes": size,
                "flags": list(COMPILE_FLAGS),
                "ng": int(lbg.size),
            }
            tmp = meta_path.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_text(json.dumps(meta))
            os.replace(tmp, meta_path)
        meta = json.loads(meta_path.read_text())
        compile_once = float(meta["compile_s"])
        lbg = np.zeros(int(meta["ng"]))
        solver = ca.nlpsol(name, "ipopt", str(library), nlp_opts)
    else:
        nlp, lbg = _symbolic_nlp(spec)
        solver = ca.nlpsol("expert", "ipopt", nlp, nlp_opts)
    built = ExpertNLP(
        spec=spec,
        solver=solver,
        lbg=lbg,
        ubg=lbg.copy(),
        compiled=compiled,
        library=library,
        build_time=time.perf_counter() - t_start - compile_time,
        compile_time=compile_time,
        compile_time_once=compile_once,
    )
    _BUILT[memo] = built
    return built


def _compile(solver: ca.Function, folder: Path, name: str, library: Path) -> tuple[float, float, int]:
    """Generate the NLP's functions as C (``generate_dependencies``) and compile them into ``library``.

    Returns:
        ``(generate_s, gcc_s, source_bytes)``.
    """
    t0 = time.perf_counter()
    cwd = os.getcwd()
    try:  # CasADi writes the generated file into the working directory
        os.chdir(folder)
        solver.generate_dependencies(f"{name}.c")
    finally:
        os.chdir(cwd)
    t1 = time.perf_counter()
    tmp = library.with_suffix(f".{os.getpid()}.tmp.so")
    cc = os.environ.get("CC", "gcc")
    subprocess.run([cc, *COMPILE_FLAGS, str(folder / f"{name}.c"), "-o", str(tmp), "-lm"], check=True)
    os.replace(tmp, library)  # atomically: a loaded library is never written into
    return t1 - t0, time.perf_counter() - t1, (folder / f"{name}.c").stat().st_size


# -- solving --------------------------------------------------------------------------------------------
def _project(spec: Spec, theta: np.ndarray, t: float, tol: float = 1e-13, max_iter: int = 30) -> np.ndarray:
    """Minimum-norm Newton steps θ ← θ + J⁺ e(θ, t) onto the task at time t."""
    theta = np.array(theta, float)
    for _ in range(max_iter):
        e = np.array(spec.error(theta, t)).ravel()
        if np.linalg.norm(e) <= tol:
            break
        theta = theta + np.linalg.lstsq(np.array(spec.jacobian(theta)), e, rcond=None)[0]
    return theta


def _guess(spec: Spec, theta0: np.ndarray, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """θ (N+1, n), θ_{n+1} (N+1,) and u (N, n) to start IPOPT from (see the module docstring)."""
    N = spec.N
    h = (spec.t[-1] - spec.t[0]) / N
    theta = np.tile(theta0, (N + 1, 1))
    u = np.zeros((N, spec.n))
    if kind == "pinv":
        for k in range(N):
            J = np.array(spec.jacobian(theta[k]))
            u[k] = np.linalg.lstsq(J, np.array(spec.xdot(spec.t[k])).ravel(), rcond=None)[0]
            if spec.formulation == "null":
                u[k] = 0.0
            if not spec.formulation.startswith("chord"):  # the pseudoinverse motion, integrated by the step
                theta[k + 1] = np.array(spec.step(theta[k], 0.0, u[k], spec.t[k])[0]).ravel()
            else:  # the resolved-rate step projected back onto the task
                theta[k + 1] = _project(spec, theta[k] + h * u[k], spec.t[k + 1], tol=1e-12)
        if spec.formulation.startswith("chord"):
            u = np.diff(theta, axis=0) / h
    elif kind != "zeros":
        raise ValueError(f"guess must be 'pinv' or 'zeros', got {kind!r}")
    _, te, _ = _rollout(spec, theta0, u)
    return theta, te, u


def _rollout(spec: Spec, theta0: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate the controls u (N, n) from θ₀: θ (N+1, n), θ_{n+1} (N+1,), cost terms (N, 3)."""
    roll = spec.step.mapaccum("rollout", spec.N, 2)
    th, te, c = roll(theta0, 0.0, np.asarray(u).T, spec.t[None, :-1])
    return (
        np.vstack([theta0, np.array(th).T]),
        np.concatenate([[0.0], np.array(te).ravel()]),
        np.array(c).T,
    )


def expert_solve(
    problem: Problem,
    N: int | None = None,
    *,
    compiled: bool = False,
    cache_dir: str | os.PathLike | None = None,
    theta0=None,
    guess: str = "pinv",
    formulation: str = "tracking",
    ipopt_options: dict | None = None,
) -> dict[str, Any]:
    """Solve ``problem`` on N intervals with the peer's NLP.

    Args:
        problem: The redres Problem.
        N: Control intervals; default ``problem.N``.
        compiled: Run the compiled NLP (built once into ``cache_dir``, see :func:`build_expert`).
        cache_dir: The compiled libraries' folder.
        theta0: θ(t₀) [rad], shape (7,); default the problem's start pose. It is projected onto the
            task's start with the peer's own kinematics (it must be within 1e-6 of it).
        guess: ``"pinv"`` (the pseudoinverse motion) or ``"zeros"`` (θ_k = θ₀, u_k = 0).
        formulation: See :func:`build_expert`.
        ipopt_options: IPOPT options over redres's defaults.

    Returns:
        ``{"cost": Q*, "objective", "terms", "iterations", "status", "solve_time", "build_time",
        "compile_time", "compile_time_once", "N", "compiled", "theta" (N+1, 7), "u" (N, 7),
        "task_error", "shooting_error"}``. ``cost`` is the discrete Q* recomputed as redres does
        its own: the optimal controls integrated from θ₀ by the same RK4 step, plus D.
        ``task_error`` is the largest node task error of that motion [m or rad].
    """
    nlp = build_expert(
        problem,
        N,
        compiled=compiled,
        cache_dir=cache_dir,
        formulation=formulation,
        ipopt_options=ipopt_options,
    )
    spec = nlp.spec
    start = problem.start_pose() if theta0 is None else np.asarray(theta0, float)
    e0 = float(np.linalg.norm(np.array(spec.error(start, spec.t[0])).ravel()))
    if e0 > START_TOLERANCE:
        raise ValueError(f"theta0 is {e0:.3g} from the task's start (tolerance {START_TOLERANCE})")
    start = _project(spec, start, spec.t[0])
    th, te, u = _guess(spec, start, guess)
    lbx, ubx = nlp.bounds(start)
    t1 = time.perf_counter()
    res = nlp.solver(x0=nlp.pack(th, te, u), lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    solve_time = time.perf_counter() - t1
    stats = nlp.solver.stats()
    status = stats.get("return_status", "unknown")
    TH, _, U = nlp.unpack(res["x"])
    theta, penalty, c = _rollout(spec, start, U)
    _, Dterms = spec.terminal(theta[-1], penalty[-1], theta[0])
    s, Dterms = c.sum(axis=0), np.array(Dterms).ravel()
    terms = {
        "velocity": float(s[0]),
        "pose": float(s[1]),
        "velocity_limit": float(s[2]),
        "state_penalty": float(Dterms[1]),
        "periodic": float(Dterms[0]),
    }
    errs = np.array(spec.error.map(spec.N + 1)(theta.T, spec.t[None, :]))
    return {
        "cost": float(sum(terms.values())),
        "objective": float(res["f"]),
        "terms": terms,
        # IPOPT reports no iteration count when it refuses the NLP before iterating
        "iterations": 0 if status == "Not_Enough_Degrees_Of_Freedom" else int(stats.get("iter_count", 0)),
        "status": status,
        "solve_time": solve_time,
        "build_time": nlp.build_time,
        "compile_time": nlp.compile_time,
        "compile_time_once": nlp.compile_time_once,
        "N": spec.N,
        "compiled": nlp.compiled,
        "theta": theta,
        "u": U,
        "task_error": float(np.abs(errs).max()),
        "shooting_error": float(np.abs(theta - TH).max()),
    }


def expert_convergence(problem: Problem, Ns: Sequence[int] = (20, 40, 80, 160), **options) -> dict[str, Any]:
    """Q*(N) of the peer on grids refined by one ratio and its Richardson limit (last three grids).

    Args:
        problem: The problem.
        Ns: At least three increasing grid sizes, the last three refined by one ratio.
        **options: Passed to :func:`expert_solve`.

    Returns:
        ``{"N", "cost", "iterations", "status", "limit", "order"}``.
    """
    rows = [expert_solve(problem, N, **options) for N in Ns]
    cost = [r["cost"] for r in rows]
    limit, order = richardson(list(Ns)[-3:], cost[-3:])
    return {
        "N": list(Ns),
        "cost": cost,
        "iterations": [r["iterations"] for r in rows],
        "status": [r["status"] for r in rows],
        "limit": limit,
        "order": order,
    }
