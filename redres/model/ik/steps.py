r"""The iterations of the inverse kinematics on the box of the joint limits.

Box-constrained Levenberg–Marquardt onto e(θ) = 0 (:func:`levenberg_marquardt`), the Gauss–Newton
projection onto Γ = {e(θ) = 0} (:func:`project`), steps along Γ within the box
(:func:`manifold_descent`) and the null-space repair of a pose outside the joint limits or inside
an obstacle (:func:`repair`, with the constraints c(θ) <= 0 of :class:`IKConstraints`), and the box
helpers they share. ``target`` is any object with ``evaluate(θ) -> (e, J)``
(:mod:`redres.model.ik.targets`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from ... import _checks
from ..robots import Robot
from ..world.obstacle import Obstacle
from ..world.self_collision import SelfCollision

__all__ = [
    "IKConstraints",
    "box_midpoint",
    "joint_box",
    "levenberg_marquardt",
    "limit_violation",
    "manifold_descent",
    "null_basis",
    "project",
    "repair",
    "wrap_toward",
]

_TWO_PI = 2.0 * np.pi


# -- the constraints ------------------------------------------------------------------------------
class IKConstraints:
    """c(θ) <= 0: the finite joint limits (θ − hi, lo − θ, when enforced) and the obstacles' rows
    (one per pair: a sphere's R² − d², a volume's penetration depth)."""

    def __init__(self, robot: Robot, obstacles: Sequence[Obstacle], lo=None, hi=None, capsules=()):
        n = robot.n
        named = [
            (ob.name if len(pairs) == 1 else f"{ob.name} {pair}", isinstance(ob, SelfCollision))
            for ob in obstacles
            for pairs in [ob.pair_names(robot, capsules)]
            for pair in pairs
        ]
        self.names = tuple(name for name, _ in named)
        #: Per row, whether it is a pair of the robot's own capsules (self-collision).
        self.self_rows = np.array([own for _, own in named], bool)
        th = ca.SX.sym("theta", n)
        # the spheres' paper residual R² − d², the others' penetration depth (<= 0: clear)
        rows = [
            ob.residual(robot, th) if ob.paper_measure else ob.penetration(robot, th, capsules)
            for ob in obstacles
        ]
        r = ca.vertcat(*rows) if obstacles else ca.SX(0, 1)
        self._r = ca.Function("r", [th], [ca.vertcat(r, ca.vec(ca.jacobian(r, th)))], ["theta"], ["out"])
        self.count = len(self.names)
        rows = []
        if lo is not None:
            for i in np.flatnonzero(np.isfinite(hi)):
                rows.append((i, 1.0, hi[i]))  # θ_i − hi_i
            for i in np.flatnonzero(np.isfinite(lo)):
                rows.append((i, -1.0, lo[i]))  # lo_i − θ_i
        self._rows = rows
        self.n = n

    def obstacle_values(self, theta: np.ndarray) -> np.ndarray:
        """The obstacles' rows r_i(θ), shape (count,)."""
        if not self.count:
            return np.zeros(0)
        return np.array(self._r(theta), dtype=float).ravel()[: self.count]

    def obstacle_max(self, theta: np.ndarray) -> float:
        """max_i r_i(θ) (<= 0: clear of every obstacle; −inf without obstacles)."""
        return float(self.obstacle_values(theta).max()) if self.count else -np.inf

    def evaluate(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """All constraint values, shape (k,), and their Jacobian, shape (k, n)."""
        k = self.count
        out = np.array(self._r(theta), dtype=float).ravel() if k else np.zeros(0)
        values = [out[:k]] if k else []
        G = [out[k:].reshape((self.n, k)).T] if k else []
        if self._rows:
            idx = np.array([i for i, _, _ in self._rows])
            sign = np.array([s for _, s, _ in self._rows])
            bound = np.array([b for _, _, b in self._rows])
            values.append(sign * (theta[idx] - bound))
            L = np.zeros((len(idx), self.n))
            L[np.arange(len(idx)), idx] = sign
            G.append(L)
        if not values:
            return np.zeros(0), np.zeros((0, self.n))
        return np.concatenate(values), np.vstack(G)


# -- the iterations -------------------------------------------------------------------------------
def levenberg_marquardt(target, theta, lo, hi, tol: float, max_iter: int) -> tuple[np.ndarray, float, int]:
    r"""Box-constrained Levenberg–Marquardt on ½‖e(θ)‖², θ kept in [lo, hi].

    Step: (J_FᵀJ_F + μI) δ_F = J_Fᵀ e on the free joints F (a joint at a bound whose descent
    direction points out of the box is held there), then θ ← clip(θ + δ). μ adapts by the gain
    ratio ρ of actual to predicted decrease (Nielsen's rule).

    Returns:
        ``(theta, residual, iterations)``.
    """
    th = np.clip(theta, lo, hi)
    e, J = target.evaluate(th)
    f = float(e @ e)
    mu, nu, it = None, 2.0, 0
    g, A = J.T @ e, J.T @ J
    history = [f]
    while it < max_iter and np.sqrt(f) >= tol:
        # stagnation (a local minimum off the point, often on a face of the box): ‖e‖ fell by
        # less than 1 % over the last 10 steps
        if len(history) > 10 and f > 0.98 * history[-11]:
            break
        scale = max(float(A.diagonal().max()), 1e-12)
        if mu is None:
            mu = 1e-3 * scale
        free = ~(((th <= lo) & (g < 0)) | ((th >= hi) & (g > 0)))
        gf = g[free]
        # a stationary point of the residual (a local minimum off the target, or on a face of the box)
        if not free.any() or np.linalg.norm(gf) <= 1e-12 * np.sqrt(f * scale):
            break
        step = np.zeros_like(th)
        step[free] = np.linalg.solve(A[np.ix_(free, free)] + mu * np.eye(int(free.sum())), gf)
        trial = np.clip(th + step, lo, hi)
        e_new, J_new = target.evaluate(trial)
        f_new = float(e_new @ e_new)
        r = e - J @ (trial - th)
        predicted = f - float(r @ r)
        rho = (f - f_new) / predicted if predicted > 0 else -1.0
        it += 1
        history.append(min(f, f_new))
        if rho > 0:
            th, e, f, J = trial, e_new, f_new, J_new
            g, A = J.T @ e, J.T @ J
            mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
        else:
            mu *= nu
            nu *= 2.0
            if mu > 1e12 * scale:
                break
    return th, float(np.sqrt(f)), it


def project(target, theta, movable, tol: float, max_iter: int = 12) -> tuple[np.ndarray, float]:
    """Gauss–Newton (minimum-norm) projection onto e(θ) = 0 moving only the ``movable`` joints.

    Stops at ``tol``, after ``max_iter`` steps, or when a step does not halve ‖e‖ (from a pose
    this close to Γ the convergence is quadratic; slower means the trial is too far).
    """
    th = theta.copy()
    last = np.inf
    for _ in range(max_iter):
        e, J = target.evaluate(th)
        res = float(np.linalg.norm(e))
        if res < tol or not res < 0.5 * last:
            return th, res
        last = res
        th[movable] += np.linalg.lstsq(J[:, movable], e, rcond=None)[0]
    return th, float(np.linalg.norm(target.evaluate(th)[0]))


def null_basis(J: np.ndarray) -> np.ndarray:
    """Orthonormal columns spanning null(J), shape (n, n − rank)."""
    _, s, Vt = np.linalg.svd(J)
    rank = int(np.sum(s > 1e-10 * max(float(s.max(initial=0.0)), 1e-300)))
    return Vt[rank:].T


def manifold_descent(
    target,
    theta: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    direction: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray | None],
    accept: Callable[[np.ndarray, np.ndarray], bool],
    tol: float,
    max_iter: int,
    halvings: int = 30,
) -> tuple[np.ndarray, int]:
    """Steps along Γ = {e(θ) = 0} within the box [lo, hi]: θ ← project(clip(θ + α d)).

    ``direction(θ, J, free)`` gives a step d in null(J[:, free]) that moves only the ``free``
    joints (None: done); the joints at a bound that a step pushes outward are held. A trial is
    taken when ``accept(trial, θ)``; α halves from 1 until one is (none after ``halvings``: done).
    The projection moves only the joints strictly inside the box, and a trial that leaves the
    box or misses Γ is refused.
    """
    th = theta.copy()
    it = 0
    for it in range(1, max_iter + 1):
        J = target.evaluate(th)[1]
        d = direction(th, J, np.ones(th.size, bool))
        if d is not None:
            held = ((th <= lo) & (d < 0)) | ((th >= hi) & (d > 0))
            if held.any():
                d = direction(th, J, ~held)
        if d is None:
            return th, it - 1
        alpha, moved = 1.0, False
        for _ in range(halvings + 1):
            trial = np.clip(th + alpha * d, lo, hi)
            trial, res = project(target, trial, (trial > lo) & (trial < hi), tol)
            if res < tol and np.all(trial >= lo) and np.all(trial <= hi) and accept(trial, th):
                th, moved = trial, True
                break
            alpha *= 0.5
        if not moved:
            return th, it
    return th, it


_MARGIN = 1e-9


def repair(target, theta, constraints: IKConstraints, tol: float, max_iter: int = 20):
    """Move a pose on Γ into c(θ) <= 0 (joint limits, obstacles) along the null space.

    Each step solves ``∇c_V(θ) d = −(c_V(θ) + margin)`` for the violated set V, d in null(J) and
    of minimum norm (Gauss–Newton), and a trial is taken when it lowers Σ max(0, c_i + margin)²
    by at least a tenth: a Gauss–Newton step toward a reachable feasible set does, and a pose
    whose piece of Γ misses that set gives up quickly.
    """

    def violation(th):
        return float(np.sum(np.maximum(constraints.evaluate(th)[0] + _MARGIN, 0.0) ** 2))

    def direction(th, J, free):
        c, G = constraints.evaluate(th)
        if np.all(c <= 0):
            return None
        bad = c + _MARGIN > 0
        Z = null_basis(J[:, free])
        if Z.shape[1] == 0:
            return None
        dz = np.linalg.lstsq(G[np.ix_(bad, free)] @ Z, -(c[bad] + _MARGIN), rcond=None)[0]
        d = np.zeros(th.size)
        d[free] = Z @ dz
        return d if np.linalg.norm(d) > 0 else None

    inf = np.full(theta.size, np.inf)
    return manifold_descent(
        target,
        theta,
        -inf,
        inf,
        direction,
        lambda trial, th: violation(trial) < 0.9 * violation(th),
        tol,
        max_iter,
        halvings=6,
    )


# -- the box ---------------------------------------------------------------------------------------
def wrap_toward(theta, reference, lo, hi, revolute) -> np.ndarray:
    """θ with each revolute joint shifted by a multiple of 2π toward ``reference``, if in [lo, hi]."""
    k = np.where(revolute, np.round((reference - theta) / _TWO_PI), 0.0)
    shifted = theta + _TWO_PI * k
    return np.where((shifted >= lo) & (shifted <= hi), shifted, theta)


def joint_box(robot: Robot, joint_limits) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(lo, hi, enforced)``: the box of the iteration (±inf when not enforced)."""
    n = robot.n
    if joint_limits is True:
        limits = robot.joint_limits
    elif joint_limits is False or joint_limits is None:
        limits = None
    else:
        limits = _checks.bounds("joint_limits", joint_limits, n)
    if limits is None:
        return np.full(n, -np.inf), np.full(n, np.inf), False
    return np.array(limits[0], float), np.array(limits[1], float), True


def box_midpoint(lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The box's midpoint, 0 for a joint without limits."""
    mid = np.zeros(lo.size)
    both = np.isfinite(lo) & np.isfinite(hi)
    mid[both] = 0.5 * (lo[both] + hi[both])
    return mid


def limit_violation(theta, lo, hi) -> float:
    """Largest excursion of θ beyond the box [lo, hi] [rad]; 0 within it."""
    return float(np.maximum(np.maximum(lo - theta, theta - hi), 0.0).max())
