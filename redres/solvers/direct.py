r"""The direct cross-check: IPOPT on a multiple-shooting transcription of the same model.

Decision variables are the node states θ_k, θ_{n+1,k} and the node controls v_k (k = 0..N,
null-space coordinates held to first order between nodes, see :mod:`redres.model`). The
shooting constraints use the model's one-interval integrator ``step`` (mapped over the
intervals), so the NLP's optimum, with ``constraints="penalty"``, minimizes exactly
the discretized Q* that the indirect method descends.

θ_{n+1} stays a *state* (as in the paper): its terminal value enters D, which keeps the NLP's
Hessian block-sparse. Writing ½k_f(Σ penalties)² into the objective would make it dense.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from .. import _checks
from ..exceptions import InvalidOptionError
from ..model.problem import Problem
from ..results.singular import warn_degenerate_basis
from ..results.solution import Solution, guess_controls, ipopt_status
from ..results.verdict import Tolerances
from . import kernel_cache, kernel_nlp, kernel_store
from .ipopt_call import call_nlpsol
from .registry import SolverSpec, register_solver

__all__ = ["DirectNLP", "build_direct", "kernels_serve", "solve_direct"]

CONSTRAINTS = ("penalty", "hard")
PERIODIC = ("penalty", "exact")

#: IPOPT options used unless overridden by ``ipopt_options``.
DEFAULT_IPOPT = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-6,
    "acceptable_tol": 1e-5,
    "max_iter": 1000,
    "mu_strategy": "adaptive",
}


@dataclass(frozen=True, eq=False)
class DirectNLP:
    """The transcribed NLP, for inspection and reuse.

    Attributes:
        nlp: CasADi's ``{"x", "f", "g"}`` dict (MX).
        nlpsol: The ``nlpsol`` IPOPT Function (expanded to SX when ``expand``).
        lbg, ubg: Bounds of the constraints ``g``.
        unpack: Function ``w -> (theta (n, N+1), theta_e (1, N+1), u (n, N))``.
        pack: Function ``(theta, theta_e, u) -> w``, its inverse.
        constraint_groups: Names and sizes of the blocks of ``g``, in order.
        constraints, periodic, free_initial_pose: The options it was built with.
        build_time: Seconds spent building.
        compile_after: Whether a solve on it starts compiling the kernels in the background once
            it has finished (``auto`` mode, the kernels serve this NLP and were not cached).
    """

    nlp: dict
    nlpsol: ca.Function
    lbg: np.ndarray
    ubg: np.ndarray
    unpack: ca.Function
    pack: ca.Function
    constraint_groups: tuple[tuple[str, int], ...]
    constraints: str
    periodic: str
    free_initial_pose: bool
    build_time: float
    compile_after: bool = False

    def bounds(self, theta0) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds ``(lbx, ubx)``: θ₀ fixed to ``theta0`` unless the pose is free, θ_{n+1}(t₀) = 0.

        The start pose enters the NLP only here, as equal bounds on the node θ₀ (IPOPT treats
        fixed variables as parameters), so one built NLP serves every start pose.
        """
        n, N1 = np.array(self.unpack.size_out(0))
        inf = np.full((n, N1), np.inf)
        lo_th, hi_th = -inf.copy(), inf.copy()
        if not self.free_initial_pose:
            lo_th[:, 0] = hi_th[:, 0] = theta0
        lo_e, hi_e = -np.full((1, N1), np.inf), np.full((1, N1), np.inf)
        lo_e[0, 0] = hi_e[0, 0] = 0.0
        uinf = np.full(self.unpack.size_out(2), np.inf)
        lbx = np.array(self.pack(lo_th, lo_e, -uinf)).ravel()
        ubx = np.array(self.pack(hi_th, hi_e, uinf)).ravel()
        return lbx, ubx


def build_direct(
    problem: Problem,
    constraints: Literal["penalty", "hard"] = "penalty",
    periodic: Literal["penalty", "exact"] = "penalty",
    free_initial_pose: bool = False,
    ipopt_options: dict | None = None,
    expand: bool = False,
    compiled: bool | None = None,
    threads: int | None = None,
    hard_instants=None,
) -> DirectNLP:
    """Transcribe the problem into an IPOPT NLP by multiple shooting.

    Args:
        problem: The problem.
        constraints: ``"penalty"``: minimize Q* exactly (eq. 14, the indirect method's cost).
            ``"hard"``: joint limits and obstacles as inequalities r(θ) <= 0 and velocity
            limits as A g(θ, u_k, t) <= b, imposed at the nodes and at the sample instants
            inside every interval where :meth:`Solution.violations` measures them; the penalty
            terms are left out of the objective.
        periodic: ``"penalty"``: the periodic terms of D in the cost (eq. 25, and the seam's
            rates for ``boundary="periodic"``). ``"exact"``: the equalities θ(t_f) = θ(t₀) (and
            v_N = v_0, which with θ closed makes θ̇(t_f) = θ̇(t₀)) instead (a periodic boundary
            only).
        free_initial_pose: Make θ(t₀) a variable with f(θ(t₀)) = x(t₀), for a local optimum on
            the self-motion manifold.
        ipopt_options: IPOPT options over :data:`DEFAULT_IPOPT`.
        expand: Expand the NLP to SX. Off by default: on the paper's example expanding costs
            2–3 s of build for no faster solve, while the mapped MX graph builds in ~0.05 s.
        compiled: The compiled interval kernels of :mod:`redres.solvers.kernel_cache` (with
            ``constraints="penalty"``, ``periodic="penalty"``, ``expand=False``): ``None``
            (default, or ``$REDRES_COMPILED``) uses them if they are in the cache and compiles
            nothing; ``True`` compiles them first if they are not (once per problem
            fingerprint, :func:`~redres.compile_kernels`); ``False`` never uses them. They give
            the same iterates and optimum as CasADi's own derivatives, several times faster.
        threads: Threads that evaluate the compiled kernels' Jacobian and Hessian products in
            each iteration; default ``$REDRES_THREADS``, else in the main thread the cores the
            machine's load leaves idle (N >= 40; 1 for fewer intervals) and 1 in a worker
            (:func:`redres.solvers.kernel_store.resolve_threads`).
        hard_instants: With ``constraints="hard"``, the verdict's instants at which the limits
            are imposed, as indices k·S + j (interval k, sample j of
            :attr:`Problem.samples_per_interval <redres.Problem.samples_per_interval>`); default
            all of them. A subset (where
            a motion comes near its limits) makes a far smaller NLP; the state limits at t_f
            are always imposed.

    Returns:
        The :class:`DirectNLP`; ``problem.model`` caches one per option set (and per cache
        state: a build after :func:`~redres.compile_kernels` uses the new kernels).
    """
    _checks.choice("constraints", constraints, CONSTRAINTS, InvalidOptionError)
    _checks.choice("periodic", periodic, PERIODIC, InvalidOptionError)
    if periodic == "exact" and not problem.closes_positions:
        raise InvalidOptionError(
            "periodic='exact' needs a periodic boundary ('periodic' or 'periodic-positions')"
        )
    if ipopt_options is not None and not isinstance(ipopt_options, dict):
        raise InvalidOptionError(
            f"ipopt_options must be a dict of IPOPT options, got {type(ipopt_options).__name__}"
        )
    opts = DEFAULT_IPOPT | dict(ipopt_options or {})
    mode = kernel_store.resolve_mode(compiled)
    threads = kernel_store.resolve_threads(threads, problem.N)
    uses_kernels = kernels_serve(problem, constraints, periodic, expand) and mode is not False
    instants = _instants(problem, constraints, hard_instants)
    key = (
        "direct",
        constraints,
        periodic,
        bool(free_initial_pose),
        expand,
        repr(sorted(opts.items(), key=str)),  # a repr: an unhashable (wrong) value reaches nlpsol
        instants,
        # a build is not reused once the problem's cache entry appears, is replaced or is discarded
        (mode, kernel_cache.entry_signature(problem), threads) if uses_kernels else None,
    )
    return problem.model.memo(
        key,
        lambda: _build(
            problem, constraints, periodic, bool(free_initial_pose), opts, expand, mode, threads, instants
        ),
    )


def _instants(problem: Problem, constraints: str, instants) -> tuple[int, ...] | None:
    """``hard_instants`` checked: sorted distinct indices k·S + j of the verdict's instants, or None."""
    if instants is None:
        return None
    if constraints != "hard":
        raise InvalidOptionError("hard_instants are the instants of constraints='hard'")
    total = problem.N * problem.samples_per_interval
    try:
        out = tuple(sorted({int(i) for i in instants}))
    except (TypeError, ValueError) as e:
        raise InvalidOptionError(
            f"hard_instants must be integers in 0..{total - 1}, got {instants!r:.60}"
        ) from e
    if not out or out[0] < 0 or out[-1] >= total:
        raise InvalidOptionError(f"hard_instants must be integers in 0..{total - 1} (at least one)")
    return out


def kernels_serve(problem: Problem, constraints: str, periodic: str, expand: bool) -> bool:
    """Whether the compiled kernels can evaluate this NLP: they integrate the penalized cost, and
    their Hessian blocks are assembled for intervals whose inputs are distinct, increasing nodes
    (the first-order hold; the cubic hold's v_{k−1} … v_{k+2} are not)."""
    return constraints == "penalty" and periodic == "penalty" and not expand and problem.hold == "linear"


def _build(
    problem: Problem,
    constraints,
    periodic,
    free_initial_pose,
    opts,
    expand,
    compiled: bool | None = None,
    threads: int = 1,
    instants: tuple[int, ...] | None = None,
) -> DirectNLP:
    """The NLP; its derivatives from the compiled interval kernels of :mod:`redres.solvers.kernel_cache` when
    ``compiled`` (None: ``$REDRES_COMPILED``, default use a cached entry if there is one) allows."""
    t_start = time.perf_counter()
    model, pb = problem.model, problem
    n, N = pb.n, pb.N
    TH = ca.MX.sym("theta", n, N + 1)
    TE = ca.MX.sym("penalty_state", 1, N + 1)
    V = ca.MX.sym("v", model.redundancy, N + 1)
    w = ca.veccat(TH, TE, V)
    tk = ca.DM(pb.t[:-1]).T

    # step's inputs on the intervals, by name, and the variables its next states must equal
    on_intervals: dict[str, ca.MX] = {"theta": TH[:, :-1], "penalty_state": TE[:, :-1]} | model.hold.of_mx(V)
    nexts = {"theta_next": TH[:, 1:], "penalty_state_next": TE[:, 1:]}
    kernels = _kernels(problem, constraints, periodic, expand, compiled)
    step = model.step if kernels is None else kernels.step  # the compiled one: nothing symbolic to load
    out = step.map(N, "serial").call({**on_intervals, "t": tk})
    shooting = [name for name in step.name_out() if name in nexts]
    f, Dterms, groups = _cost_and_groups(
        problem, TH, TE, V, out, nexts, shooting, constraints, periodic, free_initial_pose, instants
    )

    g = ca.vertcat(*[e for _, e, _, _ in groups])
    lbg = np.concatenate([np.full(e.numel(), lo) for _, e, lo, _ in groups])
    ubg = np.concatenate([np.full(e.numel(), hi) for _, e, _, hi in groups])
    nlp = {"x": w, "f": f, "g": g}
    nlp_opts = {"expand": expand, "print_time": False, "show_eval_warnings": False, "ipopt": opts}
    if kernels is not None:  # the same f and g, and their derivatives, by the compiled kernels
        f_rest = Dterms[1] + (Dterms[0] + Dterms[2] if periodic == "penalty" else 0)
        rest = [e for _, e, _, _ in groups[len(shooting) :]]
        inputs = [on_intervals[name] for name in step.name_in() if name != "t"]
        f_k, g_k, derivatives = kernel_nlp.kernel_nlp(
            kernels, w, inputs, [nexts[name] for name in shooting], pb.t[:-1], f_rest, rest, threads
        )
        nlp = {"x": w, "f": f_k, "g": g_k}
        nlp_opts |= derivatives
    try:
        name = "redres_direct" if kernels is None else "redres_direct_kernels"
        nlpsol = ca.nlpsol(name, "ipopt", nlp, nlp_opts)
    except RuntimeError as e:  # IPOPT refused an option (unknown name, wrong type or value)
        raise InvalidOptionError(_refused_ipopt_option(opts, e)) from e
    return DirectNLP(
        nlp=nlp,
        nlpsol=nlpsol,
        lbg=lbg,
        ubg=ubg,
        unpack=ca.Function("unpack", [w], [TH, TE, V], ["w"], ["theta", "penalty_state", "v"]),
        pack=ca.Function("pack", [TH, TE, V], [w], ["theta", "penalty_state", "v"], ["w"]),
        constraint_groups=tuple((name, int(e.numel())) for name, e, _, _ in groups),
        constraints=constraints,
        periodic=periodic,
        free_initial_pose=free_initial_pose,
        build_time=time.perf_counter() - t_start,
        compile_after=kernels is None
        and kernels_serve(problem, constraints, periodic, expand)
        and compiled is None,
    )


def _cost_and_groups(
    problem: Problem, TH, TE, V, out, nexts, shooting, constraints, periodic, free_initial_pose, instants
) -> tuple[ca.MX, ca.MX, list[tuple[str, ca.MX, float, float]]]:
    """The NLP's objective f, the terminal cost's terms D and its constraint groups ``(name,
    expression, lower, upper)``: the shooting gaps of the step's outputs ``out`` (the names in
    ``shooting``) against ``nexts``, then the sampled limits (``constraints="exact"``), the
    periodicity (``periodic="exact"``) and the initial pose on the task (a free initial pose)."""
    model, pb = problem.model, problem
    groups: list[tuple[str, ca.MX, float, float]] = [
        (f"shooting {name[: -len('_next')]}", ca.vec(nexts[name] - out[name]), 0.0, 0.0) for name in shooting
    ]
    cost = out["cost"]
    _, Dterms = model.terminal_cost(TH[:, -1], TE[:, -1], TH[:, 0], 0.0, V[:, -1], V[:, 0])
    if constraints == "penalty":
        f = ca.sum2(ca.sum1(cost)) + Dterms[1]
    else:
        f = ca.sum2(cost[0, :] + cost[1, :])
        groups += _sampled_limits(problem, TH, V, instants)
    if periodic == "exact":
        groups.append(("periodicity", TH[:, -1] - TH[:, 0], 0.0, 0.0))
        if pb.closes_rates:  # with θ closed, the seam's rates agree when its controls do
            groups.append(("rate periodicity", V[:, -1] - V[:, 0], 0.0, 0.0))
    else:
        f = f + Dterms[0] + Dterms[2]
    if free_initial_pose:
        groups.append(("initial pose on task", model.task_error(TH[:, 0], pb.t0), 0.0, 0.0))
    return f, Dterms, groups


def _kernels(problem: Problem, constraints, periodic, expand, compiled) -> kernel_nlp.Kernels | None:
    """The compiled kernels this NLP runs on, or None (a one-line note when asked for in vain).

    The kernels integrate the penalized cost. The kernel NLP has CasADi's values (to 1e-15) and
    sparsity for a fixed or free initial pose and for either periodicity; the IPOPT runs agree
    (same iterations, Q* within 2e-15 on paper, panda and pose, free pose too). With an exact
    periodicity the runs themselves are unstable (paper: 83 vs 85 iterations, Q* 3e-5 apart;
    unconstrained: CasADi's stops with Error_In_Step_Computation after 146, the kernels' converge
    in 23), so that NLP keeps CasADi's derivatives.
    """
    if kernels_serve(problem, constraints, periodic, expand):
        return kernel_cache.kernels_for(problem, compiled)
    if kernel_store.resolve_mode(compiled):
        kernel_store.note(
            "penalty-only",
            "redres: compiled kernels serve only constraints='penalty', periodic='penalty', expand=False; "
            "this NLP runs on CasADi's derivatives",
        )
    return None


def _sampled_limits(
    problem: Problem, TH: ca.MX, V: ca.MX, instants: tuple[int, ...] | None
) -> list[tuple[str, ca.MX, float, float]]:
    """The hard limits at the verdict's instants (``problem.samples_per_interval`` per
    interval; ``instants``, indices k·S + j, or all), by the model's one sampler, and the state
    limits at t_f."""
    model, N, S = problem.model, problem.N, problem.samples_per_interval
    idx = np.arange(N * S) if instants is None else np.asarray(instants, int)
    k, K = idx // S, idx.size
    tau = ((idx % S) * (problem.h / S))[None, :]
    controls = [V[:, nodes[k].tolist()] for nodes in model.hold.indices()]
    accelerations = problem.acceleration_limits is not None
    q, qd, *qdd = model.sampler(accelerations=accelerations).map(K)(
        TH[:, k.tolist()], *controls, ca.DM(problem.t[k]).T, tau
    )
    out = []
    if problem.state_constraint_names:
        r = model.state_constraints.map(K)(q)
        out.append(
            ("state constraints", ca.vertcat(ca.vec(r), model.state_constraints(TH[:, -1])), -np.inf, 0.0)
        )
    if problem.velocity_limits is not None:
        out.append(("velocity limits", ca.vec(model.rate_bounds.map(K)(qd)), -np.inf, 0.0))
    if accelerations:
        out.append(("acceleration limits", ca.vec(model.acceleration_bounds.map(K)(qdd[0])), -np.inf, 0.0))
    return out


def solve_direct(
    problem: Problem,
    *,
    theta0=None,
    constraints: Literal["penalty", "hard"] = "penalty",
    periodic: Literal["penalty", "exact"] = "penalty",
    free_initial_pose: bool = False,
    initial_guess: Solution | np.ndarray | None = None,
    max_iter: int | None = None,
    ipopt_options: dict | None = None,
    expand: bool = False,
    compiled: bool | None = None,
    threads: int | None = None,
    tolerances: Tolerances | dict | None = None,
    hard_instants=None,
) -> Solution:
    """Solve the problem with IPOPT by multiple shooting.

    Args:
        problem: The problem.
        theta0: The initial pose θ(t₀) [rad], shape (n,) (projected onto Γ(x(t₀))); default
            ``problem.theta0``. The model and the NLP are reused for any start pose.
        constraints: ``"penalty"`` (the same Q* as the indirect method) or ``"hard"``
            (see :func:`build_direct`).
        periodic: ``"penalty"`` or ``"exact"`` (θ(t_f) = θ(t₀) as an equality).
        free_initial_pose: Optimize θ(t₀) on the self-motion manifold, starting at ``theta0``.
        initial_guess: A Solution on the same grid, or node controls V of shape (N+1, n − m),
            to start from (with ``free_initial_pose`` a Solution's θ and θ_{n+1} too); by default
            the pseudoinverse motion (v = 0).
        max_iter: IPOPT's iteration limit (over ``ipopt_options``); default 1000
            (:data:`DEFAULT_IPOPT`).
        ipopt_options: IPOPT options over :data:`DEFAULT_IPOPT` (e.g. ``{"print_level": 5}``).
        expand: Expand the NLP to SX.
        compiled: Use the compiled interval kernels: ``None`` if cached, ``True`` compiling them
            first if needed, ``False`` never (see :func:`build_direct`).
        threads: Threads evaluating the compiled kernels (see :func:`build_direct`).
        tolerances: The :class:`~redres.Tolerances` (or a dict of some) that the Solution's
            verdict judges by; default 1e-3 in every unit (see :mod:`redres.results.verdict`).
        hard_instants: The instants of ``constraints="hard"`` (see :func:`build_direct`).

    Returns:
        A :class:`~redres.Solution` whose ``cost`` is Q* of the problem (eq. 14), recomputed by
        integrating the optimal controls from the optimal θ(t₀); ``extras["objective"]`` is
        the NLP's own objective, ``extras["kernels"]`` whether the compiled kernels evaluated
        it. A solve that IPOPT does not finish returns ``converged=False`` with IPOPT's status
        in ``solver_status``; it does not raise.

    Raises:
        KeyboardInterrupt: Ctrl-C during the solve (IPOPT catches it and stops early; that
            solve is not returned). Threads may call this on one shared problem at once.
    """
    tolerances = Tolerances.of(tolerances)
    if max_iter is not None:
        max_iter = _checks.integer("max_iter", max_iter, 0, InvalidOptionError)
        ipopt_options = dict(ipopt_options or {}) | {"max_iter": max_iter}
    start = problem.start_pose(theta0)
    warn_degenerate_basis(problem, start, problem.t0)  # before a solve that may stall there
    t0 = time.perf_counter()
    nlp = build_direct(
        problem,
        constraints,
        periodic,
        free_initial_pose,
        ipopt_options,
        expand,
        compiled,
        threads,
        hard_instants,
    )
    build_time = time.perf_counter() - t0  # ~0 when the model and this NLP were built before
    model = problem.model
    if initial_guess is None:
        v0 = np.zeros((problem.N + 1, model.redundancy))
    else:
        v0 = guess_controls(initial_guess, problem)
    if free_initial_pose and isinstance(initial_guess, Solution):
        th, te = initial_guess.theta, initial_guess.penalty_state
    else:  # the guess's controls from this solve's pose
        th, te, _ = model.rollout(start, v0)
    x0 = np.array(nlp.pack(th.T, te[None, :], v0.T)).ravel()
    lbx, ubx = nlp.bounds(start)
    t1 = time.perf_counter()
    # on a memory object of its own (threads may share the NLP); an interrupt raises KeyboardInterrupt
    res, stats = call_nlpsol(nlp.nlpsol, x0=x0, lbx=lbx, ubx=ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    solve_time = time.perf_counter() - t1
    if nlp.compile_after:  # the next solve of this problem (here or in another process) is compiled
        kernel_cache.start_background_compile(problem)
    raw = stats.get("return_status", "unknown")
    status, message = ipopt_status(raw)
    TH, _, V = nlp.unpack(res["x"])
    return Solution.from_controls(
        problem,
        np.array(V).T,
        theta0=np.array(TH[:, 0]).ravel(),
        converged=status == "converged",
        status=status,
        solver_status=raw,
        message=message,
        solver="direct",
        method=constraints + (":free-pose" if free_initial_pose else ""),
        iterations=int(stats.get("iter_count", 0)),
        solve_time=solve_time,
        build_time=build_time,
        tolerances=tolerances,
        extras={
            "kernels": nlp.nlpsol.name() == "redres_direct_kernels",
            "objective": float(res["f"]),
            "t_wall_total": stats.get("t_wall_total"),
            "constraint_groups": nlp.constraint_groups,
            "lam_g": np.array(res["lam_g"]).ravel(),
            "periodic": periodic,
        },
    )


def _refused_ipopt_option(opts: dict, err: RuntimeError) -> str:
    """The message for IPOPT options that ``nlpsol`` refused, naming the option.

    CasADi names an unknown option but not one of the wrong type or value: those are found by
    trying each option alone on a one-variable NLP (only on this error path).
    """
    unknown = re.search(r"No such IPOPT option: (\S+)", str(err))
    if unknown:
        return (
            f"unknown IPOPT option {unknown.group(1)!r} in ipopt_options; see the IPOPT options "
            "reference (https://coin-or.github.io/Ipopt/OPTIONS.html)"
        )
    x = ca.SX.sym("x")
    for k, v in opts.items():
        try:
            ca.nlpsol("probe", "ipopt", {"x": x, "f": x**2}, {"print_time": False, "ipopt": {k: v}})
        except RuntimeError as e:
            reason = str(e).strip().splitlines()[-1]
            return f"IPOPT refused ipopt_options[{k!r}] = {v!r}: {reason} (wrong type or value)"
    return f"IPOPT refused ipopt_options: {str(err).strip().splitlines()[-1]}"


register_solver(
    SolverSpec(
        "direct",
        solve_direct,
        search_max_iter=300,
        free_initial_pose=True,
        hard_constraints=True,
    )
)
