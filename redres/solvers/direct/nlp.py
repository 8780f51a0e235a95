"""The direct method's NLP, built once per formulation and backend: :func:`build_direct`.

The transcription (:mod:`~redres.solvers.direct.transcription`) in the layout the backend needs
(:mod:`~redres.solvers.direct.backends`), with its derivatives from the compiled interval kernels
(:mod:`redres.solvers.kernels`) where they serve, made into the backend's ``nlpsol``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any, Literal

import casadi as ca
import numpy as np

from ... import _checks
from ...exceptions import InvalidOptionError
from ...model.problem import Problem
from .. import kernels
from .backends import DEFAULT_BACKEND, NLPBackend, Structure, get_backend
from .transcription import Formulation, Transcription, transcribe
from .watch import IterationWatch

__all__ = ["CLOSURES", "CONSTRAINTS", "DirectNLP", "build_direct", "kernels_serve", "settings_of"]

CONSTRAINTS = ("penalty", "hard")
CLOSURES = ("penalty", "exact")


@dataclass(frozen=True, eq=False)
class DirectNLP:
    """The transcribed NLP, for inspection and reuse.

    Attributes:
        nlp: CasADi's ``{"x", "f", "g", "p"}`` dict (MX).
        nlpsol: The backend's ``nlpsol`` Function (expanded to SX when ``expand``).
        lbg, ubg: Bounds of the constraints ``g``.
        unpack: Function ``w -> (theta (n, N+1), theta_e (1, N+1), v (r, N+1))``.
        pack: Function ``(theta, theta_e, v) -> w``, its inverse.
        constraint_groups: Names and sizes of the groups of ``g`` (in ``g``'s order for the blocks
            layout; the stage layout puts their rows stage by stage).
        constraints, closure, free_initial_pose: The options it was built with.
        build_time: Seconds spent building.
        compile_after: Whether a solve on it starts compiling the kernels in the background once
            it has finished (``auto`` mode, the kernels serve this NLP and were not cached, or only
            their quick entry was).
        backend: The NLP backend's name (:mod:`~redres.solvers.direct.backends`).
        kernels: Whether the compiled kernels evaluate its derivatives.
        free: Per variable, whether it is never bounded (see :attr:`Transcription.free
            <redres.solvers.direct.transcription.Transcription.free>`).
        structure: The stage structure (stage layout), else None.
        cycle_scales: Whether the parameters p = (s_f, s_r) scale the cycle's terms of D
            (``boundary="periodic"``, ``closure="penalty"``; :meth:`parameters`), else p is empty.
    """

    nlp: dict
    nlpsol: ca.Function
    lbg: np.ndarray
    ubg: np.ndarray
    unpack: ca.Function
    pack: ca.Function
    constraint_groups: tuple[tuple[str, int], ...]
    constraints: str
    closure: str
    free_initial_pose: bool
    build_time: float
    compile_after: bool = False
    backend: str = DEFAULT_BACKEND
    kernels: bool = False
    free: np.ndarray | None = None
    structure: Structure | None = None
    watch: IterationWatch | None = None
    cycle_scales: bool = False

    def parameters(self, positions: float = 1.0, rates: float = 1.0) -> np.ndarray:
        """The parameters p of a solve: the scales of the cycle's terms of D, ½s_fΔθᵀK_fΔθ and
        ½s_rΔθ̇ᵀK_rΔθ̇ (1, 1: the problem's Q*; ``rates=0``: the cycle closes in positions only),
        where the NLP has them (:attr:`cycle_scales`), else empty (the scales must then be 1).

        Raises:
            InvalidOptionError: Scales other than 1 for an NLP that has none.
        """
        if self.cycle_scales:
            return np.array([positions, rates], float)
        if (positions, rates) != (1.0, 1.0):
            raise InvalidOptionError(
                "only boundary='periodic' with closure='penalty' scales the cycle's terms of D"
            )
        return np.zeros(0)

    @property
    def periodic(self) -> str:
        """Deprecated alias of :attr:`closure`."""
        warnings.warn(
            "DirectNLP.periodic is deprecated; use DirectNLP.closure", DeprecationWarning, stacklevel=2
        )
        return self.closure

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
        if self.free is not None and self.free.any():
            lbx[self.free], ubx[self.free] = -np.inf, np.inf
        return lbx, ubx


def settings_of(backend: NLPBackend, solver_options, ipopt_options, max_iter: int | None) -> tuple[dict, str]:
    """The backend's options of a build and the argument that gave them (for messages).

    Raises:
        InvalidOptionError: Options that are not a dict, ``ipopt_options`` for another backend,
            or both ``solver_options`` and ``ipopt_options``.
    """
    given_as = "solver_options"
    if ipopt_options is not None:
        if backend.name != "ipopt":
            raise InvalidOptionError(
                f"ipopt_options are IPOPT's; the {backend.name} backend takes solver_options"
            )
        if solver_options is not None:
            raise InvalidOptionError("give the IPOPT options once: solver_options or ipopt_options")
        solver_options, given_as = ipopt_options, "ipopt_options"
    if solver_options is not None and not isinstance(solver_options, dict):
        raise InvalidOptionError(
            f"{given_as} must be a dict of {backend.name} options, got {type(solver_options).__name__}"
        )
    return backend.settings(solver_options, max_iter), given_as


def build_direct(
    problem: Problem,
    constraints: Literal["penalty", "hard"] = "penalty",
    closure: Literal["penalty", "exact"] = "penalty",
    free_initial_pose: bool = False,
    ipopt_options: dict | None = None,
    expand: bool = False,
    compiled: bool | None = None,
    threads: int | None = None,
    hard_instants=None,
    *,
    backend: str = DEFAULT_BACKEND,
    solver_options: dict | None = None,
    max_iter: int | None = None,
    **renamed,
) -> DirectNLP:
    """Transcribe the problem into an NLP by multiple shooting, for one backend.

    Args:
        problem: The problem.
        constraints: ``"penalty"``: minimize Q* exactly (eq. 14, the indirect method's cost).
            ``"hard"``: joint limits and obstacles as inequalities r(θ) <= 0 and velocity
            limits as A g(θ, u_k, t) <= b, imposed at the nodes and at the sample instants
            inside every interval where :meth:`Solution.violations` measures them; the penalty
            terms are left out of the objective.
        closure: How the cycle of a periodic boundary closes. ``"penalty"``: the periodic terms
            of D in the cost (eq. 25, and the seam's rates for ``boundary="periodic"``).
            ``"exact"``: the equalities θ(t_f) = θ(t₀) (and v_N = v_0, which with θ closed makes
            θ̇(t_f) = θ̇(t₀)) instead (a periodic boundary only). (``periodic=`` is its deprecated
            name.)
        free_initial_pose: Make θ(t₀) a variable with f(θ(t₀)) = x(t₀), for a local optimum on
            the self-motion manifold.
        ipopt_options: IPOPT options over its defaults (the ``ipopt`` backend; as ``solver_options``).
        expand: Expand the NLP to SX (a longer build for no faster solve on the examples).
        compiled: The compiled interval kernels of :mod:`redres.solvers.kernels` (with
            ``constraints="penalty"``, ``closure="penalty"``, ``expand=False``, a backend that
            runs on them): ``None`` (default, or ``$REDRES_COMPILED``) uses them if they are in the
            cache and compiles nothing; ``True`` compiles them first if they are not (once per
            problem fingerprint, :func:`~redres.compile_kernels`); ``False`` never uses them.
            They give the same iterates and optimum as CasADi's own derivatives, several times
            faster.
        threads: Threads that evaluate the intervals' step and its derivatives in each
            iteration (the compiled kernels' Jacobian and Hessian products, or CasADi's map of
            the interpreted step); default ``$REDRES_THREADS``, else in the main thread the cores the
            machine's load leaves idle (N >= 40; 1 for fewer intervals) and 1 in a worker
            (:func:`redres.solvers.kernels.resolve_threads`).
        hard_instants: With ``constraints="hard"``, the verdict's instants at which the limits
            are imposed, as indices k·S + j (interval k, sample j of
            :attr:`Problem.samples_per_interval <redres.Problem.samples_per_interval>`); default
            all of them. A subset (where a motion comes near its limits) makes a far smaller
            NLP; the state limits at t_f are always imposed.
        backend: The NLP backend (:func:`~redres.solvers.direct.backends.backend_names`):
            ``"ipopt"`` (default) or ``"fatrop"`` (the stage layout, first-order hold only).
        solver_options: The backend's options over its defaults.
        max_iter: The backend's iteration limit (over its options).

    Returns:
        The :class:`DirectNLP`; ``problem.model`` caches one per option set (and per cache
        state: a build after :func:`~redres.compile_kernels` uses the new kernels).

    Raises:
        InvalidOptionError: An unknown option value or backend (naming the choices), options the
            backend refuses, or a formulation the backend cannot take.
    """
    if renamed:
        closure = _checks.renamed("build_direct", renamed, {"periodic": "closure"}).get("closure", closure)
    _checks.choice("constraints", constraints, CONSTRAINTS, InvalidOptionError)
    _checks.choice("closure", closure, CLOSURES, InvalidOptionError)
    if closure == "exact" and not problem.closes_positions:
        raise InvalidOptionError(
            "closure='exact' needs a periodic boundary ('periodic' or 'periodic-positions')"
        )
    kernels.restore_model(problem, compiled)  # a cached entry's model, before anything builds one
    nlp_backend = get_backend(backend)
    if not nlp_backend.available():
        raise InvalidOptionError(f"this CasADi ({ca.__version__}) has no {nlp_backend.plugin!r} plugin")  # type: ignore[attr-defined]
    opts, given_as = settings_of(nlp_backend, solver_options, ipopt_options, max_iter)
    mode = kernels.resolve_mode(compiled)
    uses_kernels = (
        kernels_serve(problem, constraints, closure, expand) and nlp_backend.kernels and mode is not False
    )
    signature = kernels.entry_signature(problem) if uses_kernels else None
    compiled_step = uses_kernels and (signature is not None or mode is True)  # else the interpreted one
    threads = kernels.resolve_threads(threads, problem.N, coarse=not compiled_step)
    form = Formulation(
        constraints, closure, bool(free_initial_pose), _instants(problem, constraints, hard_instants)
    )
    key = (
        "direct",
        constraints,
        closure,
        bool(free_initial_pose),
        expand,
        repr(sorted(opts.items(), key=str)),  # a repr: an unhashable (wrong) value reaches nlpsol
        form.instants,
        # a build is not reused once the problem's cache entry appears, is replaced or is discarded
        (mode, signature) if uses_kernels else None,
        threads,
        *(() if backend == DEFAULT_BACKEND else (backend,)),
    )
    return problem.model.memo(
        key, lambda: _build(problem, form, nlp_backend, opts, given_as, expand, mode, threads)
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


def kernels_serve(problem: Problem, constraints: str, closure: str, expand: bool) -> bool:
    """Whether the compiled kernels can evaluate this NLP: they integrate the penalized cost
    (``constraints="penalty"``, ``closure="penalty"``, not expanded) of a problem they serve
    (:func:`redres.solvers.kernels.serve`)."""
    return constraints == "penalty" and closure == "penalty" and not expand and kernels.serve(problem)


def _build(
    problem: Problem,
    form: Formulation,
    backend: NLPBackend,
    opts: dict,
    given_as: str,
    expand: bool,
    compiled: bool | None = None,
    threads: int = 1,
) -> DirectNLP:
    """The NLP; its derivatives from the compiled interval kernels when ``compiled`` (None:
    ``$REDRES_COMPILED``, default use a cached entry if there is one) allows."""
    t_start = time.perf_counter()
    backend.check(opts, given_as)
    found = _kernels(problem, form, backend, expand, compiled)
    nlp = transcribe(problem, form, backend.layout, found, threads)
    nlp_opts: dict[str, Any] = {"expand": expand, "print_time": False, "show_eval_warnings": False}
    nlp_opts |= backend.nlpsol_options(opts, nlp.structure) | nlp.derivatives
    watch = _watch(problem, nlp) if backend.watched else None
    if watch is not None:
        nlp_opts["iteration_callback"] = watch
    try:
        name = "redres_direct" if found is None else "redres_direct_kernels"
        nlpsol = ca.nlpsol(name, backend.plugin, {"x": nlp.x, "f": nlp.f, "g": nlp.g, "p": nlp.p}, nlp_opts)
    except RuntimeError as e:  # the backend refused an option (unknown name, wrong type or value)
        raise InvalidOptionError(backend.refused(opts, e, given_as)) from e
    return DirectNLP(
        nlp={"x": nlp.x, "f": nlp.f, "g": nlp.g, "p": nlp.p},
        nlpsol=nlpsol,
        lbg=nlp.lbg,
        ubg=nlp.ubg,
        unpack=nlp.unpack,
        pack=nlp.pack,
        constraint_groups=nlp.groups,
        constraints=form.constraints,
        closure=form.closure,
        free_initial_pose=form.free_initial_pose,
        build_time=time.perf_counter() - t_start,
        compile_after=(found is None or found.quick)
        and backend.kernels
        and kernels_serve(problem, form.constraints, form.closure, expand)
        and compiled is None,
        backend=backend.name,
        kernels=found is not None,
        free=nlp.free,
        structure=nlp.structure,
        watch=watch,
        cycle_scales=int(nlp.p.numel()) == 2,
    )


def _watch(problem: Problem, nlp: Transcription) -> IterationWatch:
    """The iteration watch of a transcribed NLP: its node poses, the problem's joint limits and the
    end effector's position error at the nodes (:mod:`redres.solvers.direct.watch`)."""
    x = ca.MX.sym("x", nlp.x.numel())
    nodes = ca.Function("nodes", [x], [nlp.unpack(x)[0]])
    n, N1 = problem.n, problem.N + 1
    lower, upper = (
        (np.full(n, -np.inf), np.full(n, np.inf)) if problem.joint_limits is None else problem.joint_limits
    )
    th = ca.MX.sym("theta", n, N1)
    err = problem.kinematics.error.map(N1)(th, ca.DM(problem.t).T)
    dim = min(problem.robot.dim, problem.m)
    off = ca.sqrt(ca.sum1(err[:dim, :] ** 2))
    tracking = ca.Function("node_tracking", [th], [off])
    sizes = (nlp.x.numel(), nlp.g.numel(), nlp.p.numel())
    bounds = (nlp.lbg, nlp.ubg)
    return IterationWatch("redres_watch", sizes, nodes, lower, upper, tracking, problem.robot.reach, bounds)


def _kernels(
    problem: Problem, form: Formulation, backend: NLPBackend, expand, compiled
) -> kernels.Kernels | None:
    """The compiled kernels this NLP runs on, or None (a one-line note when asked for in vain).

    The kernel NLP has CasADi's values (to 1e-15) and sparsity for a fixed or free initial pose
    and for either closure. With an exact closure the runs themselves are unstable (IPOPT's
    iterations and Q* differ between derivatives that agree to 1e-15), so that NLP keeps CasADi's
    derivatives.
    """
    if not backend.kernels:
        if kernels.resolve_mode(compiled):
            kernels.note(
                f"no-kernels-{backend.name}",
                f"redres: the {backend.name} backend runs on CasADi's derivatives (it takes no compiled "
                "kernels)",
            )
        return None
    if kernels_serve(problem, form.constraints, form.closure, expand):
        return kernels.kernels_for(problem, compiled)
    if kernels.resolve_mode(compiled):
        kernels.note(
            "penalty-only",
            "redres: compiled kernels serve only constraints='penalty', closure='penalty', expand=False "
            "(first-order hold); this NLP runs on CasADi's derivatives",
        )
    return None
