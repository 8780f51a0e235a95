r"""The direct method's multiple-shooting transcription of a Problem, in the order a backend needs.

Decision variables are the node states θ_k, θ_{n+1,k} and the node controls v_k (k = 0..N,
null-space coordinates held between the nodes, see :mod:`redres.model`). The shooting
constraints use the model's one-interval integrator ``step`` (mapped over the intervals), so the
NLP's optimum, with ``constraints="penalty"``, minimizes exactly the discretized Q* that the
indirect method descends. θ_{n+1} stays a *state* (as in the paper): its terminal value enters D,
which keeps the Hessian block-sparse (½k_f(Σ penalties)² in the objective would make it dense).

The constraint groups, in order: the shooting gaps; with ``constraints="hard"`` the limits at the
verdict's sample instants (and the state limits at t_f); with ``closure="exact"`` the cycle's
equalities; with a free initial pose the pose on the task at t₀.

Two layouts (:data:`~redres.solvers.direct.backends.LAYOUTS`), one NLP:

- ``"blocks"``: w = (θ_0..θ_N, θ_{n+1,0..N}, v_0..v_N), the groups one after the other;
- ``"stages"``: per stage k the state x_k = (θ_k, θ_{n+1,k}, v_k, and for a periodic problem the
  start it closes on, θ₀ and v₀, carried along) and the control u_k = v_{k+1}; per stage the
  dynamics x_{k+1} = (step(θ_k, θ_{n+1,k}, v_k, u_k), u_k, the carried start), then the limits of
  interval k. Every term then depends on one stage only, as a structure-exploiting backend
  needs (the first-order hold: the cubic one's interval reads four nodes). At its optimum
  u_k = v_{k+1}: the same Q*.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...exceptions import InvalidOptionError
from ...model.problem import Problem
from .. import kernels as kernel_door
from .backends import LAYOUTS, Structure

__all__ = ["Formulation", "Transcription", "scales_cycle", "transcribe"]


@dataclass(frozen=True)
class Formulation:
    """What is transcribed.

    Attributes:
        constraints: ``"penalty"`` (Q* exactly) or ``"hard"`` (the limits as inequalities).
        closure: ``"penalty"`` (the cycle's terms of D in the cost) or ``"exact"`` (equalities).
        free_initial_pose: θ(t₀) a variable, on the task at t₀.
        instants: With ``"hard"``, the verdict's instants k·S + j imposed (None: all).
    """

    constraints: str
    closure: str
    free_initial_pose: bool
    instants: tuple[int, ...] | None = None


@dataclass(frozen=True, eq=False)
class Transcription:
    """The NLP of one formulation in one layout.

    Attributes:
        x, f, g: The variables, objective and constraints (MX).
        p: The NLP's parameters (MX): for ``boundary="periodic"`` with ``closure="penalty"`` the
            scales (s_f, s_r) of the cycle's two terms of D, ½s_fΔθᵀK_fΔθ + ½s_rΔθ̇ᵀK_rΔθ̇ (1, 1:
            the problem's Q*; s_r = 0: the paper's positions-only cycle), else empty.
        lbg, ubg: Bounds of ``g``.
        pack: ``(theta (n, N+1), penalty_state (1, N+1), v (r, N+1)) -> w``.
        unpack: ``w -> (theta, penalty_state, v)``.
        free: Per variable, whether it is never bounded (the stage layout's controls and carried
            start, which equalities tie to the nodes).
        groups: The constraint groups' names and sizes, in the order of the blocks layout.
        structure: The stage structure (the ``"stages"`` layout), else None.
        derivatives: The ``nlpsol`` options ``grad_f``, ``jac_g``, ``hess_lag`` when the compiled
            kernels evaluate the NLP, else empty.
    """

    x: ca.MX
    f: ca.MX
    g: ca.MX
    p: ca.MX
    lbg: np.ndarray
    ubg: np.ndarray
    pack: ca.Function
    unpack: ca.Function
    free: np.ndarray
    groups: tuple[tuple[str, int], ...]
    structure: Structure | None
    derivatives: dict


@dataclass
class _Group:
    """A block of constraints: its expression and bounds, and per row its stage and (a shooting
    row) the index in w of the variable it defines, else -1."""

    name: str
    expr: ca.MX
    lo: float
    hi: float
    stage: np.ndarray
    defines: np.ndarray


class _Variables:
    """The decision variables of a layout and the views of them the groups are made of."""

    def __init__(self, problem: Problem, layout: str):
        n, N, r = problem.n, problem.N, problem.n - problem.m
        self.layout = layout
        if layout == "blocks":
            TH = ca.MX.sym("theta", n, N + 1)
            TE = ca.MX.sym("penalty_state", 1, N + 1)
            V = ca.MX.sym("v", r, N + 1)
            self.w = ca.veccat(TH, TE, V)
            self.TH, self.TE, self.V = TH, TE, V
            self.controls = V  # the hold's inputs are columns of it
            self.columns = problem.model.hold.indices()
            self.start_theta, self.start_v = TH[:, 0], V[:, 0]
            self.extra: list[_Group] = []
            self.free = np.zeros(int(self.w.numel()), bool)
            self.pack = ca.Function("pack", [TH, TE, V], [self.w], ["theta", "penalty_state", "v"], ["w"])
            self.unpack = ca.Function("unpack", [self.w], [TH, TE, V], ["w"], ["theta", "penalty_state", "v"])
            return
        carry_theta, carry_v = problem.closes_positions, problem.closes_rates
        th = [ca.MX.sym(f"theta_{k}", n) for k in range(N + 1)]
        te = [ca.MX.sym(f"penalty_state_{k}") for k in range(N + 1)]
        v = [ca.MX.sym(f"v_{k}", r) for k in range(N + 1)]
        c_th = [ca.MX.sym(f"theta0_{k}", n) for k in range(N + 1)] if carry_theta else []
        c_v = [ca.MX.sym(f"v0_{k}", r) for k in range(N + 1)] if carry_v else []
        u = [ca.MX.sym(f"u_{k}", r) for k in range(N)]
        self.states = [
            [th[k], te[k], v[k], *([c_th[k]] if carry_theta else []), *([c_v[k]] if carry_v else [])]
            for k in range(N + 1)
        ]
        stages = [ca.vertcat(*self.states[k], *([u[k]] if k < N else [])) for k in range(N + 1)]
        self.w = ca.vertcat(*stages)
        self.TH, self.TE, self.V = ca.horzcat(*th), ca.horzcat(*te), ca.horzcat(*v)
        U = ca.horzcat(*u)
        self.controls = ca.horzcat(self.V, U)  # v_k is column k, u_k = v_{k+1} column N + 1 + k
        k = np.arange(N)
        self.columns = (k, N + 1 + k)
        CT = ca.horzcat(*c_th) if carry_theta else None
        CV = ca.horzcat(*c_v) if carry_v else None
        self.start_theta = CT[:, N] if CT is not None else self.TH[:, 0]  # what D and the closure read
        self.start_v = CV[:, N] if CV is not None else self.V[:, 0]
        self.sizes = [int(sum(p.numel() for p in s)) for s in self.states]
        self.free = np.zeros(int(self.w.numel()), bool)
        at = 0
        for kk in range(N + 1):  # the carried start and the controls: never bounded
            at += n + 1 + r
            width = (n if carry_theta else 0) + (r if carry_v else 0) + (r if kk < N else 0)
            self.free[at : at + width] = True
            at += width
        defines = lambda sel: self.where(sel)
        self.extra = [
            _Group("shooting v", ca.vec(self.V[:, 1:] - U), 0.0, 0.0, np.repeat(k, r), defines(self.V[:, 1:]))
        ]
        for name, C, start in (("theta0", CT, self.TH[:, 0]), ("v0", CV, self.V[:, 0])):
            if C is None:
                continue
            size = int(C.size1())
            self.extra.append(
                _Group(
                    f"carry {name}",
                    ca.vec(C[:, 1:] - C[:, :-1]),
                    0.0,
                    0.0,
                    np.repeat(k, size),
                    defines(C[:, 1:]),
                )
            )
            self.extra.append(
                _Group(f"start {name}", C[:, 0] - start, 0.0, 0.0, np.zeros(size, int), np.full(size, -1))
            )
        THs, TEs, Vs = (
            ca.MX.sym("theta", n, N + 1),
            ca.MX.sym("penalty_state", 1, N + 1),
            ca.MX.sym("v", r, N + 1),
        )
        packed = [
            ca.vertcat(
                THs[:, kk], TEs[:, kk], Vs[:, kk],
                *([THs[:, 0]] if carry_theta else []), *([Vs[:, 0]] if carry_v else []),
                *([Vs[:, kk + 1]] if kk < N else []),
            )
            for kk in range(N + 1)
        ]  # fmt: skip
        self.pack = ca.Function(
            "pack", [THs, TEs, Vs], [ca.vertcat(*packed)], ["theta", "penalty_state", "v"], ["w"]
        )
        self.unpack = ca.Function(
            "unpack", [self.w], [self.TH, self.TE, self.V], ["w"], ["theta", "penalty_state", "v"]
        )

    def where(self, selection: ca.MX) -> np.ndarray:
        """The index in w of every entry of ``selection`` (a selection of w), column-major."""
        nw = int(self.w.numel())
        at = np.array(ca.Function("where", [self.w], [ca.vec(selection)])(np.arange(nw, dtype=float)), float)
        return np.rint(at).astype(int).ravel()

    def inputs(self) -> dict[str, ca.MX]:
        """The hold's control inputs of every interval, by name (r, N each)."""
        names = ("v", "v_next") if self.layout == "stages" else None
        if names is None:
            return {}
        return {name: self.controls[:, cols.tolist()] for name, cols in zip(names, self.columns, strict=True)}


def transcribe(
    problem: Problem,
    form: Formulation,
    layout: str,
    kernels: kernel_door.Kernels | None = None,
    threads: int = 1,
) -> Transcription:
    """The problem's NLP for ``form`` in ``layout`` (see the module docstring), its derivatives
    from the compiled ``kernels`` when given (the penalty formulation in the blocks layout: the
    ``nlpsol`` options that take them are IPOPT's).

    Raises:
        InvalidOptionError: The stage layout of a hold that reads more than two nodes per interval.
    """
    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r}")
    if kernels is not None and layout != "blocks":
        raise ValueError("the kernel NLP is assembled in the blocks layout")
    if layout == "stages" and problem.hold != "linear":
        raise InvalidOptionError(
            f"the stage layout holds v_k and v_(k+1) per interval: hold='linear' only, this problem has "
            f"hold={problem.hold!r} (use backend='ipopt')"
        )
    model, pb = problem.model, problem
    N = pb.N
    var = _Variables(problem, layout)
    TH, TE, V = var.TH, var.TE, var.V
    tk = ca.DM(pb.t[:-1]).T

    # step's inputs on the intervals, by name, and the variables its next states must equal
    held = model.hold.of_mx(V) if layout == "blocks" else var.inputs()
    on_intervals: dict[str, ca.MX] = {"theta": TH[:, :-1], "penalty_state": TE[:, :-1]} | held
    nexts = {"theta_next": TH[:, 1:], "penalty_state_next": TE[:, 1:]}
    step = model.step if kernels is None else kernels.step  # the compiled one: nothing symbolic to load
    # the intervals on ``threads`` threads (CasADi's map; its derivatives are mapped the same way)
    mapped = step.map(N, "thread", threads) if threads > 1 else step.map(N, "serial")
    out = mapped.call({**on_intervals, "t": tk})
    shooting = [name for name in step.name_out() if name in nexts]
    k = np.arange(N)
    groups = [
        _Group(
            f"shooting {name[: -len('_next')]}",
            ca.vec(nexts[name] - out[name]),
            0.0,
            0.0,
            np.repeat(k, int(nexts[name].size1())),
            var.where(nexts[name]) if layout == "stages" else np.array([], int),
        )
        for name in shooting
    ]
    n_shooting = len(groups)
    groups += var.extra
    p = ca.MX.sym("cycle_scales", 2 if scales_cycle(problem, form.closure) else 0)
    f, Dterms = _cost(problem, var, out, form, groups, p)

    g = ca.vertcat(*[grp.expr for grp in groups])
    lbg = np.concatenate([np.full(grp.expr.numel(), grp.lo) for grp in groups])
    ubg = np.concatenate([np.full(grp.expr.numel(), grp.hi) for grp in groups])
    order, structure = None, None
    if layout == "stages":
        order, structure = _stage_order(var, groups, lbg == ubg)
        lbg, ubg = lbg[order], ubg[order]
    derivatives: dict = {}
    if order is not None:
        g = g[order.tolist()]
    elif kernels is not None:  # the same f and g, and their derivatives, by the compiled kernels
        f_rest = Dterms[1] + (_cycle_terms(Dterms, p) if form.closure == "penalty" else 0)
        rest = [grp.expr for grp in groups[n_shooting:]]
        inputs = [on_intervals[name] for name in step.name_in() if name != "t"]
        nxt = [nexts[name] for name in shooting]
        f, g, derivatives = kernel_door.kernel_nlp(
            kernels, var.w, inputs, nxt, pb.t[:-1], f_rest, rest, threads, p
        )
    return Transcription(
        x=var.w,
        f=f,
        g=g,
        p=p,
        lbg=lbg,
        ubg=ubg,
        pack=var.pack,
        unpack=var.unpack,
        free=var.free,
        groups=tuple((grp.name, int(grp.expr.numel())) for grp in groups),
        structure=structure,
        derivatives=derivatives,
    )


def scales_cycle(problem: Problem, closure: str) -> bool:
    """Whether the NLP's parameters scale the cycle's terms of D: ``boundary="periodic"`` (positions
    and rates) with ``closure="penalty"``."""
    return problem.closes_rates and closure == "penalty"


def _cycle_terms(Dterms: ca.MX, p: ca.MX) -> ca.MX:
    """The cycle's terms of D (positions, rates), scaled by the parameters ``p`` where it has two."""
    if p.numel() == 2:
        return p[0] * Dterms[0] + p[1] * Dterms[2]
    return Dterms[0] + Dterms[2]


def _cost(problem: Problem, var: _Variables, out, form: Formulation, groups: list[_Group], p: ca.MX):
    """The objective f and the terminal cost's terms D (the cycle's scaled by the parameters ``p``,
    see :attr:`Transcription.p`); appends the groups after the shooting gaps: the sampled limits
    (``constraints="hard"``), the cycle (``closure="exact"``) and the initial pose on the task (a
    free initial pose)."""
    model, pb = problem.model, problem
    TH, TE, V = var.TH, var.TE, var.V
    N = pb.N
    cost = out["cost"]
    _, Dterms = model.terminal_cost(TH[:, -1], TE[:, -1], var.start_theta, 0.0, V[:, -1], var.start_v)
    if form.constraints == "penalty":
        f = ca.sum2(ca.sum1(cost)) + Dterms[1]
    else:
        f = ca.sum2(cost[0, :] + cost[1, :])
        groups += _sampled_limits(problem, var, form.instants)
    if form.closure == "exact":
        n, r = pb.n, model.redundancy
        groups.append(
            _Group("periodicity", TH[:, -1] - var.start_theta, 0.0, 0.0, np.full(n, N), np.full(n, -1))
        )
        if pb.closes_rates:  # with θ closed, the seam's rates agree when its controls do
            groups.append(
                _Group("rate periodicity", V[:, -1] - var.start_v, 0.0, 0.0, np.full(r, N), np.full(r, -1))
            )
    else:
        f = f + _cycle_terms(Dterms, p)
    if form.free_initial_pose:
        e = model.task_error(TH[:, 0], pb.t0)
        groups.append(
            _Group(
                "initial pose on task",
                e,
                0.0,
                0.0,
                np.zeros(int(e.numel()), int),
                np.full(int(e.numel()), -1),
            )
        )
    return f, Dterms


def _sampled_limits(problem: Problem, var: _Variables, instants: tuple[int, ...] | None) -> list[_Group]:
    """The hard limits at the verdict's instants (``problem.samples_per_interval`` per
    interval; ``instants``, indices k·S + j, or all), by the model's one sampler, and the state
    limits at t_f."""
    model, N, S = problem.model, problem.N, problem.samples_per_interval
    TH = var.TH
    idx = np.arange(N * S) if instants is None else np.asarray(instants, int)
    k, K = idx // S, idx.size
    tau = ((idx % S) * (problem.h / S))[None, :]
    controls = [var.controls[:, cols[k].tolist()] for cols in var.columns]
    accelerations = problem.acceleration_limits is not None
    q, qd, *qdd = model.sampler(accelerations=accelerations).map(K)(
        TH[:, k.tolist()], *controls, ca.DM(problem.t[k]).T, tau
    )
    out = []
    none = lambda size: np.full(size, -1)
    if problem.state_constraint_names:
        r = model.state_constraints.map(K)(q)
        nc = int(r.size1())
        out.append(
            _Group(
                "state constraints",
                ca.vertcat(ca.vec(r), model.state_constraints(TH[:, -1])),
                -np.inf,
                0.0,
                np.concatenate([np.repeat(k, nc), np.full(nc, N)]),
                none(nc * (K + 1)),
            )
        )
    if problem.velocity_limits is not None:
        e = ca.vec(model.rate_bounds.map(K)(qd))
        out.append(_Group("velocity limits", e, -np.inf, 0.0, np.repeat(k, e.numel() // K), none(e.numel())))
    if accelerations:
        e = ca.vec(model.acceleration_bounds.map(K)(qdd[0]))
        out.append(
            _Group("acceleration limits", e, -np.inf, 0.0, np.repeat(k, e.numel() // K), none(e.numel()))
        )
    return out


def _stage_order(var: _Variables, groups: list[_Group], equality: np.ndarray) -> tuple[np.ndarray, Structure]:
    """The rows of the blocks order put stage by stage: per stage k < N its shooting rows in the
    order of the state x_{k+1} they define, then the other rows of stage k; and the structure."""
    stage = np.concatenate([grp.stage for grp in groups])
    defines = np.concatenate([grp.defines for grp in groups])
    N = len(var.states) - 1
    order, ng = [], []
    for k in range(N + 1):
        gap = np.flatnonzero((stage == k) & (defines >= 0))
        gap = gap[np.argsort(defines[gap], kind="stable")]
        if k < N and gap.size != var.sizes[k + 1]:
            raise ValueError(f"stage {k}: {gap.size} shooting rows for a state of {var.sizes[k + 1]}")
        path = np.flatnonzero((stage == k) & (defines < 0))
        order += [gap, path]
        ng.append(int(path.size))
    rows = np.concatenate(order)
    r = int(var.V.size1())
    structure = Structure(
        nx=tuple(var.sizes),
        nu=tuple([r] * N + [0]),
        ng=tuple(ng),
        equality=tuple(bool(e) for e in equality[rows]),
    )
    return rows, structure
