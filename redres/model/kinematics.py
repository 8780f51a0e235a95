r"""The kinematics layer between robots, tasks and the model.

What every other module needs to know of a robot driving a task, as public CasADi Functions and
numpy helpers:

- :func:`task_kinematics` turns a robot and a task into the task error
  ``e(θ, t) = x_d(t) − f(θ)`` (for a :class:`~redres.PoseTask` also the orientation error) and
  the task Jacobian ``J(θ)`` (∂f/∂θ, or the geometric ``[J_p; J_ω]``);
- :func:`null_space` gives orthonormal rows spanning null(J) as a smooth SX expression (and
  the joint motion of null-space coordinates without forming them), and :func:`null_directions`
  chooses its joint directions once per problem (never from a start pose);
- :func:`cholesky` and its substitutions are the written-out small factorizations they use;
- :func:`project_to_manifold` is *the* Gauss–Newton (minimum-norm) projection of a pose onto the
  self-motion manifold Γ(x(t)) = {θ : e(θ, t) = 0};
- :func:`vee` is the vector of a skew-symmetric matrix;
- :func:`evaluate` calls a Function on numbers without CasADi's per-call conversions;
- :func:`function_hash` is the content hash that fingerprints are made of.
"""

from __future__ import annotations

import hashlib
import threading
import weakref
from collections.abc import Callable
from itertools import combinations
from math import comb
from typing import TYPE_CHECKING, Any, NamedTuple, TypeGuard, cast

import casadi as ca
import numpy as np

from ..exceptions import InvalidProblemError, PoseError

if TYPE_CHECKING:
    from .robots import Robot
    from .tasks import AxisTask, PoseTask, Task

__all__ = [
    "MAX_DIRECTION_CHOICES",
    "NORM_GUARD",
    "NullSpace",
    "TaskKinematics",
    "basis_conditioning",
    "best_directions",
    "cholesky",
    "cholesky_solve",
    "cofactors",
    "evaluate",
    "function_hash",
    "null_directions",
    "null_space",
    "null_space_basis",
    "project_poses",
    "project_to_manifold",
    "sample_box",
    "solve_lower",
    "solve_upper",
    "task_kinematics",
    "vee",
]


class TaskKinematics(NamedTuple):
    """The task error and Jacobian of a robot driving a task.

    Attributes:
        error: ``error(theta (n,), t) -> e (m,)``: x_d(t) − f(θ); for a pose task the last three
            entries are the orientation error ½ vee(R_d Rᵀ − R R_dᵀ) (≈ the rotation vector from R
            to R_d, base frame), for an axis task the last two the axis error (norm 2 tan(φ/2)).
        jacobian: ``jacobian(theta (n,)) -> J (m, n)``: ∂f/∂θ, or the geometric [J_p; J_ω] (for
            an axis task [J_p; T(a) J_ω]).
    """

    error: ca.Function
    jacobian: ca.Function


def vee(S):
    """The vector (3,) of a skew-symmetric 3×3 matrix ``S`` (CasADi or numpy)."""
    if isinstance(S, np.ndarray):
        return np.array([S[2, 1], S[0, 2], S[1, 0]])
    return ca.vertcat(S[2, 1], S[0, 2], S[1, 0])


def _oriented(task: Task) -> TypeGuard[PoseTask]:
    """Whether ``task`` has an orientation R_d(t) (the interface of a :class:`~redres.PoseTask`)."""
    return task.has_orientation


def _axial(task: Task) -> TypeGuard[AxisTask]:
    """Whether ``task`` has a tool axis (the interface of an :class:`~redres.AxisTask`)."""
    return task.has_axis


def task_kinematics(robot: Robot, task: Task) -> TaskKinematics:
    """The task error and task Jacobian Functions of ``robot`` driving ``task``.

    A task with an orientation (``task.has_orientation``, as for :class:`~redres.PoseTask`)
    uses the geometric Jacobian: rows 4–6 map joint rates to the end effector's angular
    velocity in the base frame, ω = J_ω θ̇. A task with a tool axis (:class:`~redres.AxisTask`)
    has rows 4–5 ``T(a) J_ω``, the angular velocity normal to the tool axis a(θ) in the
    task's frame T(a), and the axis error ``2 T(d)(a × d)/(1 + a·d)`` (see the class).

    The Jacobian is the robot's closed form (:meth:`~redres.Robot.geometric_jacobian`, from
    the joint axes and origins, O(n)) where it has one, else autodiff of f(θ) (and of R(θ)).

    Raises:
        InvalidProblemError: The task turns (an orientation or a tool axis) and the robot has no
            orientation R(θ).
    """
    th, t = ca.SX.sym("theta", robot.n), ca.SX.sym("t")
    p = robot.forward_kinematics(th)
    err = task.position(t) - p
    turns = task.has_orientation or task.has_axis
    J = robot.geometric_jacobian(th, orientation=turns)
    R = robot.rotation(th) if turns else None
    if turns and R is None:
        raise InvalidProblemError(f"a {type(task).__name__} needs a robot with an orientation R(θ)")
    if J is None:
        J = ca.jacobian(p, th)
        if R is not None:  # [ω_i]× = (∂R/∂θ_i) Rᵀ
            Jw = [vee(ca.jacobian(ca.vec(R), th[i]).reshape((3, 3)) @ R.T) for i in range(robot.n)]
            J = ca.vertcat(J, ca.horzcat(*Jw))
    if R is not None and _oriented(task):
        S = task.rotation(t) @ R.T
        err = ca.vertcat(err, 0.5 * vee(S - S.T))
    elif R is not None and _axial(task):
        a, d = R @ ca.DM(task.axis), task.direction(t)
        err = ca.vertcat(err, 2 * task.tangent_frame(d) @ ca.cross(a, d) / ca.fmax(1 + ca.dot(a, d), 1e-12))
        J = ca.vertcat(J[:3, :], task.tangent_frame(a) @ J[3:, :])
    return TaskKinematics(
        ca.Function("task_error", [th, t], [err], ["theta", "t"], ["e"]),
        ca.Function("task_jacobian", [th], [J], ["theta"], ["J"]),
    )


class NullSpace(NamedTuple):
    """An orthonormal basis of null(J) as SX expressions of J (see :func:`null_space`).

    Attributes:
        basis: Z, shape (n − m, n): Z Jᵀ = 0 and Z Zᵀ = I.
        motion: ``v (n − m,) -> Zᵀv (n,)``, the joint motion of null-space coordinates v,
            computed without forming Z (far fewer operations when n − m is large).
    """

    basis: ca.SX
    motion: Callable[[ca.SX], ca.SX]


def cholesky(A: ca.SX) -> list[list]:
    """The lower Cholesky factor of a symmetric positive-definite k×k SX matrix, written out.

    Only the lower triangle of ``A`` is read.
    """
    k = A.size1()
    L: list[list] = [[None] * k for _ in range(k)]
    for j in range(k):
        L[j][j] = ca.sqrt(A[j, j] - sum((L[j][i] ** 2 for i in range(j)), ca.SX(0)))
        for i in range(j + 1, k):
            L[i][j] = (A[i, j] - sum((L[i][q] * L[j][q] for q in range(j)), ca.SX(0))) / L[j][j]
    return L


def solve_lower(L: list[list], B: ca.SX) -> ca.SX:
    """L⁻¹B by forward substitution, for the factor of :func:`cholesky` and B (k, c)."""
    k, cols = len(L), []
    for c in range(B.size2()):
        y: list = [None] * k
        for i in range(k):
            y[i] = (B[i, c] - sum((L[i][q] * y[q] for q in range(i)), ca.SX(0))) / L[i][i]
        cols.append(ca.vertcat(*y))
    return ca.horzcat(*cols)


def solve_upper(L: list[list], B: ca.SX) -> ca.SX:
    """L⁻ᵀB by back substitution, for the factor of :func:`cholesky` and B (k, c)."""
    k, cols = len(L), []
    for c in range(B.size2()):
        x: list = [None] * k
        for i in reversed(range(k)):
            x[i] = (B[i, c] - sum((L[q][i] * x[q] for q in range(i + 1, k)), ca.SX(0))) / L[i][i]
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols)


def cholesky_solve(L: list[list], B: ca.SX) -> ca.SX:
    """(LLᵀ)⁻¹B for the factor of :func:`cholesky`: two triangular substitutions, B (k, c)."""
    return solve_upper(L, solve_lower(L, B))


#: Largest number of joint-direction choices that :func:`null_directions` tries one by one.
MAX_DIRECTION_CHOICES = 20_000
#: Added under the square root of the cofactor vector's norm (n − m = 1; finite where J is singular).
NORM_GUARD = 1e-24


def null_space(J: ca.SX, directions: tuple[int, ...] | None = None) -> NullSpace:
    r"""An orthonormal basis Z of null(J), J (m, n), smooth in θ wherever it is defined.

    The controls of every interval are held in these coordinates (:mod:`redres.model`), so the
    basis must not jump:

    - n − m = 1: the normalized generalized cross product of J's rows (the cofactors), smooth
      wherever J has full rank (no choice of any kind);
    - n − m >= 2: the joint directions e_j, j in ``directions`` (E, n − m columns of I),
      projected on null(J) by P = I − J⁺J and orthonormalized in that order (Gram–Schmidt on
      the columns of PE). It is computed without P: with J_c the m columns of J left out of E
      and B = J_c⁻¹J_E, the columns of N = [I; −B] (chosen; left-out joints) span null(J), and
      PE = N(NᵀN)⁻¹, so Gram–Schmidt on PE is Gram–Schmidt on N in the reverse order, reversed.
      NᵀN = I + BᵀB is an identity plus a rank-m term (no cancellation), whose Cholesky factor
      has rank-m structure below its diagonal: Zᵀv takes O(m²(n − m) + m³) operations, against
      Gram–Schmidt's O(n(n − m)²). It is defined where J_c is invertible, i.e. where the
      projected directions are independent (σ_min(PE) = σ_min(L⁻¹J_c), LLᵀ = JJᵀ);
      :func:`null_directions` picks the directions that are best conditioned over the task's
      whole self-motion manifold.
    """
    m, n = J.shape
    if n - m == 1:
        z = ca.vertcat(*cofactors(J))
        Z = (z / ca.sqrt(ca.dot(z, z) + NORM_GUARD)).T  # smooth; 0 (no self-motion) where J is singular
        return NullSpace(Z, lambda v: Z.T @ v)
    if directions is None or len(directions) != n - m:
        raise ValueError(f"null_space needs {n - m} joint directions for n - m = {n - m}")
    r = n - m
    chosen = list(reversed(directions))  # see above: Gram–Schmidt of N in reverse order
    left_out = sorted(set(range(n)) - set(directions))
    Jc = J[:, left_out]
    # B = J_c⁻¹J_E, (m, r): N = [e_j; −B] in (chosen, left-out) joints. By normal equations with a
    # relative guard of 1e-14: finite (a basis that the Solution flags) where J_c is singular
    # (e.g. joints collinear with the hand in a straight arm), ~1e-14/σ² off elsewhere
    JcJc = Jc.T @ Jc
    guard = 1e-14 * ca.trace(JcJc) / m + 1e-300
    B = cholesky_solve(cholesky(JcJc + guard * ca.SX.eye(m)), Jc.T @ J[:, chosen])
    # NᵀN = I + BᵀB = LLᵀ: L_kk = √d_k, L_ik = b_iᵀc_k (i > k), with d_k = 1 + b_kᵀS_k b_k,
    # c_k = S_k b_k / √d_k and S_{k+1} = S_k − c_k c_kᵀ (S_1 = I, the Schur complements)
    S = ca.SX.eye(m)
    bs, roots, cs = [B[:, k] for k in range(r)], [], []
    for b in bs:
        Sb = S @ b
        root = ca.sqrt(1 + ca.dot(b, Sb))
        c = Sb / root
        roots.append(root)
        cs.append(c)
        S = S - c @ c.T

    def full(w: list, rest: ca.SX) -> ca.SX:  # the n-vector with w on the chosen joints, rest on the others
        out = dict(zip(chosen, w, strict=True)) | {j: rest[i] for i, j in enumerate(left_out)}
        return ca.vertcat(*(out[j] for j in range(n)))

    def motion(v: ca.SX) -> ca.SX:  # Zᵀv = N L⁻ᵀ(v reversed): back substitution, then N
        acc, w = ca.SX.zeros(m), []  # w[r-1], ..., w[0]
        for k in reversed(range(r)):
            w.append((v[r - 1 - k] - ca.dot(cs[k], acc)) / roots[k])
            acc = acc + bs[k] * w[-1]
        return full(w[::-1], -acc)

    rows = []  # Z = (L⁻¹Nᵀ) reversed: forward substitution on the rows of Nᵀ
    Nt = [full([ca.SX(1.0 if q == k else 0.0) for q in range(r)], -bs[k]).T for k in range(r)]
    acc = ca.SX.zeros(m, n)
    for k in range(r):
        rows.append((Nt[k] - bs[k].T @ acc) / roots[k])
        acc = acc + cs[k] @ rows[-1]
    return NullSpace(ca.vertcat(*reversed(rows)), motion)


def cofactors(J: ca.SX) -> list:
    r"""The cofactors c_i = (−1)^i det(J without column i) of an m × (m + 1) SX matrix J, i = 0..m.

    The minors of the first k rows on every set of k columns are built from those of k − 1 rows
    (Laplace expansion along row k, each minor once): Σ_k C(m+1, k)·k products in all. For a
    6 × 7 J that is as many instructions after CSE as m + 1 determinants by cofactor expansion
    (801), but four times faster to build.
    """
    m, n = J.shape
    minors: dict[tuple[int, ...], ca.SX] = {(): ca.SX(1)}
    for k in range(1, m + 1):
        nxt = {}
        for cols in combinations(range(n), k):
            acc = ca.SX(0)
            for pos, j in enumerate(cols):
                term = J[k - 1, j] * minors[cols[:pos] + cols[pos + 1 :]]
                acc = acc + term if (pos + k - 1) % 2 == 0 else acc - term
            nxt[cols] = acc
        minors = nxt
    return [(-1) ** i * minors[tuple(j for j in range(n) if j != i)] for i in range(n)]


def null_space_basis(J: ca.SX, directions: tuple[int, ...] | None = None) -> ca.SX:
    """Orthonormal rows Z, shape (n − m, n), spanning the null space of J: :func:`null_space`'s basis."""
    return null_space(J, directions).basis


def null_directions(problem, samples: int = 48, seed: int = 0) -> tuple[int, ...] | None:
    """The n − m joint directions of :func:`null_space_basis` for a problem (None if n − m = 1).

    Poses are sampled on the self-motion manifolds Γ(x(t)) of the task (random joint angles at
    random times t, projected by Gauss–Newton); for every choice of n − m joints the smallest
    singular value of P(θ)E (E the chosen columns of I) is taken over the samples, and the
    choice with the largest such value wins: the basis is then as well conditioned as it can be
    over the whole manifold. It depends on the robot and the task only, never on a start pose.
    That value is σ_min(L⁻¹J_c), LLᵀ = JJᵀ and J_c the m columns of J left out (an m×m
    matrix, whatever n). With more than :data:`MAX_DIRECTION_CHOICES` choices, the joints left
    out are chosen one by one instead (greedily: each the one that keeps that value largest).
    """
    n, m = problem.n, problem.m
    if n - m == 1:
        return None
    rng = np.random.default_rng(seed)
    lo, hi = sample_box(problem.robot.revolute, problem.joint_limits)
    times = rng.uniform(problem.t0, problem.tf, samples)
    poses, ok = project_poses(problem.kinematics, rng.uniform(lo, hi, (samples, n)), times, 1e-8, 30)
    poses = poses[ok]
    if not len(poses):  # nothing reachable found: condition the basis over the joint box instead
        poses = rng.uniform(lo, hi, (samples, n))
    return best_directions(_mapped(problem.kinematics.jacobian, poses))[0]


def _mapped(f: ca.Function, *columns: np.ndarray) -> np.ndarray:
    """``f`` at K points in one mapped call: ``columns`` (K, ·) each, the output (K, *shape)."""
    K = columns[0].shape[0]
    out = np.array(f.map(K)(*[np.asarray(c, float).reshape(K, -1).T for c in columns]), dtype=float)
    rows, cols = f.size_out(0)
    return np.moveaxis(out.reshape(rows, K, cols), 1, 0) if cols > 1 else out.T


def project_poses(
    kinematics: TaskKinematics, thetas, times, tol: float, max_iter: int
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`project_to_manifold` of K poses at once (one mapped CasADi call per Gauss–Newton step).

    Each pose takes the steps its own projection would (θ ← θ + J⁺e, J⁺ by the SVD with
    lstsq's cut-off, all poses at once), and stops when ‖e‖ < ``tol``.

    Args:
        kinematics: The task error and Jacobian.
        thetas: Poses [rad], shape (K, n).
        times: The time [s] of each pose's task point, shape (K,).
        tol: ‖e‖ at which a pose stops.
        max_iter: Largest number of steps.

    Returns:
        ``(poses (K, n), converged (K,))``: the projected poses and which reached ``tol``.
    """
    th = np.array(thetas, dtype=float)
    times = np.asarray(times, float).reshape(-1, 1)
    err = _mapped(kinematics.error, th, times)
    active = np.linalg.norm(err, axis=1) >= tol
    for _ in range(max_iter):
        if not active.any():
            break
        idx = np.flatnonzero(active)
        Js = _mapped(kinematics.jacobian, th[idx])
        cut = np.finfo(float).eps * max(Js.shape[1:])
        th[idx] += (np.linalg.pinv(Js, rtol=cut) @ err[idx][:, :, None])[:, :, 0]
        err[idx] = _mapped(kinematics.error, th[idx], times[idx])
        active[idx] = np.linalg.norm(err[idx], axis=1) >= tol
    return th, ~active


def sample_box(revolute, joint_limits, revolute_within_limits: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The box ``(lo, hi)``, (n,) each, that random poses are drawn from.

    A revolute joint spans one turn, [−π, π] (within its joint limits when
    ``revolute_within_limits``); a prismatic joint [m] spans its joint limits, a side without a
    limit 2π beyond the other one ([−π, π] without either).

    Args:
        revolute: Which joints are revolute, (n,) bool (:attr:`Robot.revolute <redres.Robot.revolute>`).
        joint_limits: ``(lower, upper)``, (n,) each, or None.
        revolute_within_limits: Whether revolute joints stay within their limits.
    """
    rev = np.asarray(revolute, bool)
    lo, hi = np.full(rev.size, -np.pi), np.full(rev.size, np.pi)
    if joint_limits is None:
        return lo, hi
    jlo, jhi = (np.asarray(b, float) for b in joint_limits)
    if revolute_within_limits:
        lo, hi = np.maximum(jlo, -np.pi), np.minimum(jhi, np.pi)
    plo = np.where(np.isfinite(jlo), jlo, np.where(np.isfinite(jhi), jhi - 2 * np.pi, -np.pi))
    phi = np.where(np.isfinite(jhi), jhi, plo + 2 * np.pi)
    return np.where(rev, lo, plo), np.where(rev, hi, phi)


def best_directions(Js) -> tuple[tuple[int, ...], float]:
    """The n − m joint directions best conditioned over poses, Js (K, m, n) their Jacobians.

    Returns:
        ``(directions, value)``: the choice whose smallest σ_min(P E) over the poses is largest
        (every choice, the first of the best winning; greedily above
        :data:`MAX_DIRECTION_CHOICES`), and that value.
    """
    Ks = _whitened(np.asarray(Js, float))
    m, n = Ks.shape[1:]

    def worst(left_out: np.ndarray) -> np.ndarray:  # per set of columns left out, min over poses
        sub = np.moveaxis(Ks[:, :, left_out], 2, 0)  # (sets, poses, m, size of a set)
        return np.linalg.svd(sub, compute_uv=False)[..., -1].min(axis=1)

    if comb(n, m) <= MAX_DIRECTION_CHOICES:  # every choice; the first of the best wins
        kept = np.array(list(combinations(range(n), n - m)))
        values = worst(np.array([sorted(set(range(n)) - set(c)) for c in kept]))
        k = int(np.argmax(values))
        return tuple(int(c) for c in kept[k]), float(values[k])
    out: list[int] = []  # too many choices: the m joints left out are chosen one by one
    for _ in range(m):
        rest = [j for j in range(n) if j not in out]
        values = worst(np.array([[*out, j] for j in rest]))
        out.append(rest[int(np.argmax(values))])
    return tuple(j for j in range(n) if j not in out), float(values.max())


def project_to_manifold(
    kinematics: TaskKinematics,
    theta,
    t: float,
    tol: float = 1e-12,
    max_iter: int = 60,
    accept: float | None = None,
) -> np.ndarray:
    """Gauss–Newton (minimum-norm) projection of a pose onto Γ(x(t)) = {θ : e(θ, t) = 0}.

    Each step is θ ← θ + J⁺(θ) e(θ, t) (least squares), which moves θ the least to first order.

    Args:
        kinematics: The task error and Jacobian (:func:`task_kinematics`).
        theta: The pose [rad], shape (n,).
        t: The time [s] whose task point to project on.
        tol: ‖e‖ [task units] at which the iteration stops.
        max_iter: Largest number of Gauss–Newton steps.
        accept: Largest ‖e‖ accepted after ``max_iter`` steps (default ``tol``).

    Returns:
        The projected pose, shape (n,), with ‖e‖ < tol (or <= accept).

    Raises:
        PoseError: The iteration did not reach ``tol`` (a singular or unreachable pose), with the
            residual it reached.
    """
    th = np.array(theta, dtype=float).reshape(-1)
    err = evaluate(kinematics.error, th, t)[0].ravel()
    for _ in range(max_iter):
        if np.linalg.norm(err) < tol:
            return th
        J = evaluate(kinematics.jacobian, th)[0]
        th = th + np.linalg.lstsq(J, err, rcond=None)[0]
        err = evaluate(kinematics.error, th, t)[0].ravel()
    residual = float(np.linalg.norm(err))
    limit = tol if accept is None else accept
    if residual < tol or residual <= limit:
        return th
    raise PoseError(
        f"Gauss-Newton projection onto the self-motion manifold did not converge (residual "
        f"{residual:.3g} > {limit:g}): the pose is singular or the point is out of reach; "
        "redres.inverse_kinematics finds a pose from several start poses",
        residual,
        limit,
    )


def _whitened(Js: np.ndarray) -> np.ndarray:
    """L⁻¹J per pose (LLᵀ = JJᵀ), Js (K, m, n): σ_min(P E) = σ_min(L⁻¹J_c), J_c the m columns of
    J that E leaves out (an m×m matrix, whatever n)."""
    m = Js.shape[1]
    return np.linalg.solve(np.linalg.cholesky(Js @ np.swapaxes(Js, 1, 2) + 1e-12 * np.eye(m)), Js)


def basis_conditioning(Js, directions: tuple[int, ...]) -> np.ndarray:
    """σ_min(P(θ)E) for the joint directions of :func:`null_space`, per pose, Js (K, m, n) -> (K,).

    The null-space coordinates are well defined where it is far from 0 (1 at best); where it
    vanishes the projected directions are dependent and Z turns abruptly with θ.
    """
    Js = np.asarray(Js, float)
    n = Js.shape[2]
    left_out = sorted(set(range(n)) - set(directions))
    return np.linalg.svd(_whitened(Js)[:, :, left_out], compute_uv=False)[:, -1]


_buffers = threading.local()  # per thread: Function -> its evaluation buffer


def evaluate(f: ca.Function, *args) -> list[np.ndarray]:
    """``f`` at numbers, its outputs as dense numpy arrays (the values ``np.array(f(*args))`` gives).

    Through a buffer of preallocated arrays kept per thread and Function (``Function.buffer``:
    a memory object of its own), so that a call costs microseconds rather than CasADi's
    conversions of every argument and result (the self-motion tracing makes ~30 000 calls).
    """
    cache = getattr(_buffers, "cache", None)
    if cache is None:
        cache = _buffers.cache = weakref.WeakKeyDictionary()
    slot = cache.get(f)
    if slot is None:
        buffer, run = f.buffer()
        ins = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        outs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        for i, a in enumerate(ins):
            buffer.set_arg(i, a.data)  # type: ignore[call-arg]  # the stub asks a size the binding infers
        for i, r in enumerate(outs):
            buffer.set_res(i, r.data)  # type: ignore[call-arg]  # the stub asks a size the binding infers
        # shape, and (rows, cols) of the nonzeros (column-major: CasADi's order) unless dense
        where = [
            [(sp.shape, None if sp.is_dense() else sp.get_triplet()) for sp in sparsities]
            for sparsities in (
                [f.sparsity_in(i) for i in range(f.n_in())],
                [f.sparsity_out(i) for i in range(f.n_out())],
            )
        ]
        slot = cache[f] = (buffer, run, ins, outs, *where)
    buffer, run, ins, outs, where_in, where_out = cast(tuple[Any, Any, list, list, list, list], slot)
    for a, x, (shape, nz) in zip(ins, args, where_in, strict=True):
        x = np.asarray(x, float)
        a[:] = x.ravel(order="F") if nz is None else x.reshape(shape, order="F")[nz]
    run()
    if buffer.ret() != 0:
        raise RuntimeError(f"evaluation of {f.name()} failed (return code {buffer.ret()})")
    result = []
    for r, (shape, nz) in zip(outs, where_out, strict=True):
        if nz is None:
            result.append(r.reshape(shape, order="F").copy())
        else:
            dense = np.zeros(shape)
            dense[nz] = r
            result.append(dense)
    return result


def function_hash(*items) -> str:
    """A short content hash (16 hex digits) of CasADi Functions, arrays and plain values.

    Functions are hashed by their serialized form, arrays by dtype, shape and bytes, everything
    else by ``repr``; two objects with equal hashes give the same results.
    """
    h = hashlib.sha256()
    for x in items:
        if isinstance(x, ca.Function):
            h.update(x.serialize().encode())
        elif isinstance(x, np.ndarray):
            h.update(f"{x.dtype}{x.shape}".encode() + np.ascontiguousarray(x).tobytes())
        else:
            h.update(repr(x).encode())
        h.update(b"\x00")
    return h.hexdigest()[:16]
