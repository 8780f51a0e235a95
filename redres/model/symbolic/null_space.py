r"""The null space of the task Jacobian: an orthonormal basis Z(θ), smooth in θ, and the joint
directions it is built on.

- :func:`null_space` gives orthonormal rows spanning null(J) as a smooth SX expression (and the
  joint motion of null-space coordinates without forming them), :func:`null_space_basis` the
  rows only;
- :func:`null_directions` chooses its joint directions once per problem (never from a start
  pose), :func:`best_directions` from the Jacobians at sampled poses, and
  :func:`basis_conditioning` says how well the chosen ones are conditioned at a pose.
"""

from __future__ import annotations

from collections.abc import Callable
from itertools import combinations
from math import comb
from typing import TYPE_CHECKING, NamedTuple

import casadi as ca
import numpy as np

from ..tasks.kinematics import mapped, project_poses, sample_box
from .cholesky import cholesky, cholesky_solve

if TYPE_CHECKING:
    from .protocols import ProblemFields

__all__ = [
    "MAX_DIRECTION_CHOICES",
    "NORM_GUARD",
    "NullSpace",
    "basis_conditioning",
    "best_directions",
    "cofactors",
    "null_directions",
    "null_space",
    "null_space_basis",
]


class NullSpace(NamedTuple):
    """An orthonormal basis of null(J) as SX expressions of J (see :func:`null_space`).

    Attributes:
        basis: Z, shape (n − m, n): Z Jᵀ = 0 and Z Zᵀ = I.
        motion: ``v (n − m,) -> Zᵀv (n,)``, the joint motion of null-space coordinates v,
            computed without forming Z (far fewer operations when n − m is large).
    """

    basis: ca.SX
    motion: Callable[[ca.SX], ca.SX]


#: Largest number of joint-direction choices that :func:`null_directions` tries one by one.
MAX_DIRECTION_CHOICES = 20_000
#: Added under the square root of the cofactor vector's norm (n − m = 1; finite where J is singular).
NORM_GUARD = 1e-24


def null_space(J: ca.SX, directions: tuple[int, ...] | None = None) -> NullSpace:
    r"""An orthonormal basis Z of null(J), J (m, n), smooth in θ wherever it is defined.

    The controls of every interval are held in these coordinates (:mod:`redres.model.symbolic.model`), so the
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
    (Laplace expansion along row k, each minor once): Σ_k C(m+1, k)·k products in all, as many
    instructions after CSE as m + 1 determinants by cofactor expansion and faster to build.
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


def null_directions(problem: ProblemFields, samples: int = 48, seed: int = 0) -> tuple[int, ...] | None:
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
    return best_directions(mapped(problem.kinematics.jacobian, poses))[0]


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
