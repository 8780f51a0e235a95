r"""A benchmark peer: the global redundancy-resolution problem written by hand, as a CasADi expert would.

Nothing of redres's :class:`~redres.Model`, kinematics or compiled kernels is used. The peer reads a
:class:`~redres.Problem`'s public numbers (task, weights, limits, obstacles, grid) and writes the
same continuous optimal-control problem with

- **its own Franka Panda kinematics**: the modified (Craig) DH parameters of
  :func:`redres.examples.panda` written out below, the flange 0.107 m along the last z axis, and
  the geometric Jacobian J = [J_p; J_ω] from the joint axes z_i and origins o_i
  (J_p[:, i] = z_i × (p − o_i), J_ω[:, i] = z_i);
- **plain multiple shooting**: node states θ_k ∈ ℝⁿ and θ_{n+1,k} (k = 0..N), controls u_k ∈ ℝⁿ
  in joint space, constant on interval k, one RK4 step per interval of (θ, θ_{n+1}, running
  cost); θ₀ and θ_{n+1,0} = 0 fixed by equal bounds;
- the cost Q* = D + Σ_k ∫ G* dt with G* = ½θ̇ᵀWθ̇ + k_h p(θ) + ½ Σ K_t,i max(0, (A θ̇ − b)_i)²,
  θ̇_{n+1} = Σ φ_i max(0, r_i(θ))² (joint limits and sphere obstacles: panda_problem() has one,
  against the elbow), p(θ) = 1/√max(det(J_p J_pᵀ), 1e-12) (the position rows, as redres's default
  pose cost for both Panda problems) and D = ½ΔθᵀK_fΔθ + ½k_f θ_{n+1}(t_f)² (periodic) or
  ½k_f θ_{n+1}(t_f)²;
- a CasADi **SX interval step mapped in an MX graph** (``Function.map(N)``), IPOPT with the exact
  Hessian and redres's :data:`~redres.solvers.direct.backends.ipopt.DEFAULT_IPOPT` tolerances.

**Formulations** (:data:`FORMULATIONS`; the task error is e = x_d(t) − f(θ) and, for a pose task,
the orientation error ½ vee(R_d Rᵀ − R R_dᵀ)):

- ``"tracking"`` (default): the control is the joint rate at the node, θ̇(t_k) = u_k, imposed by
  the node equalities **J(θ_k)u_k = ẋ_d(t_k)**; inside the interval the rate keeps the task,
  θ̇ = u_k + J⁺(θ)(ẋ_d(t) − J(θ)u_k) with J⁺ = Jᵀ(JJᵀ)⁻¹ (``ca.solve``). The task holds to the
  RK4 error (O(h⁴), 2e-5 m at N = 16).
- ``"chord"``: θ̇ = u_k exactly, the task as node equalities e(θ_k, t_k) = 0, k = 1..N. θ(t) is the
  piecewise-linear interpolant of poses on the self-motion manifolds; RK4 integrates θ exactly
  and the running cost by Simpson's rule along the chord. The chords cut the corners: Q*(N)
  approaches the limit from below with order 2.
- ``"null"``: the rate of ``"tracking"`` with J(θ_k)u_k = 0 (u_k the null-space part, the form
  θ̇ = J⁺ẋ_d + (I − J⁺J)u_k with the node equality that removes the m flat directions of u_k).
- ``"chord+velocity"``: θ̇ = u_k with both node equalities, for the record. With
  θ_{k+1} = θ_k + h u_k and e(θ_{k+1}, t_{k+1}) = 0, J(θ_k)u_k = ẋ_d(t_k) adds m conditions per
  interval; expanding f(θ_k + h u_k) = x_d(t_{k+1}) then forces D²f[u_k, u_k] = ẍ_d, i.e. Jθ̈ = 0:
  another continuous problem. IPOPT fails on panda_problem() (iteration limit, or locally
  infeasible) and refuses panda_pose_problem() (2m = 12 equalities for n = 7 controls per interval).

**Why the continuous problem is redres's.** redres moves θ̇ = J⁺ẋ_d + (I − J⁺J)u, so its motions
are exactly the curves on the self-motion manifolds, f(θ(t)) = x_d(t) for all t, with the cost
of θ̇. The first three formulations have the same dynamics and cost in the limit (the rate is
θ̇ = J⁺ẋ_d + (I − J⁺J)u_k, or the chord rate between manifold points), so their Q*(N) share
redres's limit: measured agreement 1e-12 relative (Richardson of orders 2 and 4 from
N = 160, 320, 640) on both Panda problems, see ``EXPERT_NOTES.md``.

**Start.** The NLP starts from the pseudoinverse motion: u_k = J⁺(θ_k)ẋ_d(t_k) integrated by
the step (``"tracking"``; ``"null"``: u_k = 0, the pseudoinverse motion itself), or the resolved-rate step
θ_k + h J⁺ẋ_d projected back onto the task by minimum-norm Newton steps with u_k the chord rates
(``"chord"``); θ_{n+1} rolled out (``guess="zeros"``: θ_k = θ₀, u_k = 0).

**Compiled mode.** The whole NLP (f, g, ∇f, ∂g/∂w and the Lagrangian Hessian that IPOPT asks
for) is generated once as C by ``nlpsol(...).generate_dependencies`` and compiled with
``gcc -O1 -fPIC -shared`` into ``cache_dir``, under a key of every number that enters the NLP;
later runs load the library with ``nlpsol(name, "ipopt", "<library>.so")`` (no symbolic NLP
graph; the SX step is still built, for the start and for Q*).

Run ``python -m redres.reports.expert panda --N 15 [--compiled --cache-dir DIR]`` for one timed solve
in a fresh process (a JSON line), ``--redres`` to time :func:`redres.solve_direct` the same way,
and ``--bench MODE@N,...`` for alternating fresh-process runs (see :func:`benchmark`).
"""

from typing import TYPE_CHECKING

from ..._lazy import lazy_attributes

if TYPE_CHECKING:
    from .formulation import FORMULATIONS, PandaKinematics, geometric_jacobian, panda_chain
    from .nlp import ExpertNLP, build_expert, expert_convergence, expert_solve
    from .timing import benchmark, main


__all__ = [
    "FORMULATIONS",
    "ExpertNLP",
    "PandaKinematics",
    "benchmark",
    "build_expert",
    "expert_convergence",
    "expert_solve",
    "geometric_jacobian",
    "main",
    "panda_chain",
]


#: Each public name -> the module it is imported from on first use (:mod:`redres._lazy`).
_LAZY: dict[str, str] = {
    **dict.fromkeys(["FORMULATIONS", "PandaKinematics", "geometric_jacobian", "panda_chain"], ".formulation"),
    **dict.fromkeys(["ExpertNLP", "build_expert", "expert_convergence", "expert_solve"], ".nlp"),
    **dict.fromkeys(["benchmark", "main"], ".timing"),
}
#: The submodules, imported on first use as attributes too.
_SUBMODULES = ("formulation", "nlp", "timing")

__getattr__, __dir__ = lazy_attributes(__name__, globals(), _LAZY, _SUBMODULES)
