r"""The self-motion manifold Γ(x(t₀)) = {θ : f(θ) = x(t₀)} (eq. 34) and its parameterization by α.

Two parameterizations, one interface (:meth:`SelfMotionManifold.theta`,
:meth:`~SelfMotionManifold.coordinates`, :meth:`~SelfMotionManifold.grid`):

- **analytic**, for a planar 3-link arm with a 2-D position task: α is the absolute angle
  φ₃ = θ₁ + θ₂ + θ₃ of the last link [rad] and the *branch* is the elbow sign of θ₂
  (+1: θ₂ >= 0, −1: θ₂ < 0); the wrist is then placed and the first two links solved in
  closed form;
- **numeric**, for any robot: Gauss–Newton (minimum-norm) projection onto Γ. For n − m = 1
  every connected component of Γ is traced by null-space continuation (predictor along the unit
  null vector, corrector by projection) and parameterized by its arc length α ∈ [0, L)
  [rad of joint motion]; the branch is the component's index. For n − m >= 2, α are coordinates
  along an orthonormal basis of null(J(θ_ref)) at a reference pose, projected onto Γ (a local
  chart; :attr:`SelfMotionManifold.chart` holds the basis, and the checkpoints of stage 2 record
  it, because the same α means another pose in another chart).

The angles of revolute joints (:attr:`Robot.revolute <redres.Robot.revolute>`) are taken modulo
2π, in [−π, π); prismatic joints [m] are taken as they are (never wrapped, compared or sampled as
angles).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ... import _checks
from ..._casadi import evaluate
from ...exceptions import InvalidOptionError, PoseError
from ...model.problem import Problem
from ...model.robots import PlanarArm
from ...model.tasks.kinematics import project_to_manifold, sample_box

__all__ = ["SelfMotionManifold", "wrap"]


def _generator(rng) -> np.random.Generator:
    """A Generator: a fresh one seeded by an int, or the Generator given."""
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def wrap(theta, revolute) -> np.ndarray:
    """Poses (..., n) with each revolute joint's angle taken modulo 2π into [−π, π), the other
    joints as they are; ``revolute`` (n,) bool."""
    a = np.asarray(theta, float)
    return np.where(revolute, (a + np.pi) % (2 * np.pi) - np.pi, a)


@dataclass
class _Component:
    """One traced closed curve of Γ: poses (K, n) and cumulative arc length (K+1,)."""

    poses: np.ndarray
    s: np.ndarray

    @property
    def length(self) -> float:
        return float(self.s[-1])


class SelfMotionManifold:
    """The poses that put the end effector on the task's start point x(t₀).

    Args:
        problem: The problem (its robot, task and t₀; its joint limits and obstacles are used
            by :meth:`feasible`).
        kind: ``"auto"`` (analytic where it exists), ``"analytic"`` or ``"numeric"``.
        step: Arc-length step of the numeric tracing [rad].
        samples: Number of random start poses used to find every component (numeric, n − m = 1).
        rng: Random state of those poses: an int seed or a ``numpy.random.Generator``.
        reference: Reference pose of the numeric chart (n − m >= 2) and first start of the tracing
            (n − m = 1) [rad], shape (n,); default problem.theta0, else the first random pose
            that projects onto Γ.
    """

    def __init__(
        self,
        problem: Problem,
        kind: str = "auto",
        step: float = 0.02,
        samples: int = 64,
        rng: int | np.random.Generator = 0,
        reference=None,
        **renamed,
    ):
        old = _checks.renamed("SelfMotionManifold", renamed, {"seeds": "samples", "seed": "rng"})
        samples, rng = old.get("samples", samples), old.get("rng", rng)
        _checks.choice("kind", kind, ("auto", "analytic", "numeric"), InvalidOptionError)
        self.problem = problem
        self.x0 = problem.task.position(problem.t0)
        self.dim = problem.n - problem.m
        self.revolute = problem.robot.revolute
        analytic_ok = isinstance(problem.robot, PlanarArm) and problem.n == 3 and problem.m == 2
        if kind == "analytic" and not analytic_ok:
            raise InvalidOptionError(
                "the analytic manifold needs a 3-link PlanarArm with a 2-D position task"
            )
        self.kind = "analytic" if (kind == "auto" and analytic_ok) or kind == "analytic" else "numeric"
        self._model = problem.model
        if reference is None:
            reference = problem.theta0
        self.reference = (
            None if reference is None else self.project(_checks.vector("reference", reference, problem.n))
        )
        self.components: list[_Component] = []
        self.chart: np.ndarray | None = None
        self.idle: tuple[int, ...] = ()
        if self.kind == "numeric":
            reference = self._first_pose(samples, rng) if self.reference is None else self.reference
            self.reference = reference
            self.idle = idle_joints(self, rng)
            self.dim -= len(self.idle)
            if not self.traced:
                self.chart = chart_basis(np.array(self._model.jacobian(reference)), self.idle)
        if self.traced:
            self._trace_all(step, samples, rng)

    # -- the public interface ----------------------------------------------------------
    @property
    def traced(self) -> bool:
        """Whether Γ is a set of traced curves (numeric, n − m = 1, no idle joint), α their arc length."""
        return self.kind == "numeric" and self.problem.n - self.problem.m == 1 and not self.idle

    @property
    def branches(self) -> tuple[int, ...]:
        """The discrete branch labels: (+1, −1) analytic, component indices numeric (n − m = 1)."""
        if self.kind == "analytic":
            return (1, -1)
        return tuple(range(len(self.components))) if self.traced else (0,)

    def alpha_range(self, branch) -> tuple[float, float]:
        """The interval of α on a branch (one period for the closed curves)."""
        if self.kind == "analytic":
            return (-np.pi, np.pi)
        if self.traced:
            return (0.0, self.components[branch].length)
        return (-np.pi, np.pi)

    def theta(self, alpha, branch=None) -> np.ndarray:
        """The pose θ(α) on Γ, shape (n,), with |f(θ) − x(t₀)| < 1e-10.

        Raises:
            PoseError: No pose has this α (e.g. the wrist out of reach of the first links).
            InvalidOptionError: α is not n − m finite numbers, or the branch is unknown.
        """
        try:
            alpha = np.atleast_1d(np.asarray(alpha, float))
        except (TypeError, ValueError) as e:
            raise InvalidOptionError(f"alpha must be {self.dim} numbers, got {alpha!r:.60}") from e
        if alpha.shape != (self.dim,):
            raise InvalidOptionError(f"alpha must have {self.dim} entries, got {alpha.shape}")
        if not np.all(np.isfinite(alpha)):
            raise InvalidOptionError(f"alpha must be finite, got {alpha.tolist()}")
        branch = self.branches[0] if branch is None else branch
        if branch not in self.branches:
            raise InvalidOptionError(f"unknown branch {branch!r}; choose one of: {self.branches}")
        if self.kind == "analytic":
            return self._analytic(float(alpha[0]), branch)
        if self.traced:
            return self._on_component(float(alpha[0]), branch)
        reference, chart = self._chart_origin()
        return self.project(reference + chart.T @ alpha)

    def _chart_origin(self) -> tuple[np.ndarray, np.ndarray]:
        """The reference pose and the chart's basis (rows) of a numeric manifold that is not traced."""
        if self.reference is None or self.chart is None:
            raise RuntimeError(f"a {self.kind} manifold of dimension {self.dim} has no chart")
        return self.reference, self.chart

    def coordinates(self, theta) -> tuple[np.ndarray, int]:
        """``(alpha, branch)`` of a pose on (or near) Γ."""
        theta = np.asarray(theta, float)
        if self.kind == "analytic":
            return np.array([float(wrap(theta.sum(), True))]), (1 if wrap(theta[1], True) >= 0 else -1)
        if self.traced:
            best: tuple[float, int, float] = (np.inf, 0, 0.0)
            for b, c in enumerate(self.components):
                K = len(c.poses)
                k = int(np.linalg.norm(self._wrap(c.poses - theta), axis=1).argmin())
                for j in ((k - 1) % K, k):  # the two segments at the nearest vertex
                    seg = self._wrap(c.poses[(j + 1) % K] - c.poses[j])
                    rel = self._wrap(theta - c.poses[j])
                    f = float(np.clip(rel @ seg / (seg @ seg), 0.0, 1.0))
                    d = float(np.linalg.norm(rel - f * seg))
                    if d < best[0]:
                        best = (d, b, c.s[j] + f * (c.s[j + 1] - c.s[j]))
            return np.array([best[2]]), best[1]
        reference, chart = self._chart_origin()
        return chart @ (theta - reference), 0

    def grid(self, points_per_branch: int) -> list[tuple[np.ndarray, int]]:
        """Equally spaced ``(alpha, branch)`` over every branch (per dimension for n − m >= 2)."""
        out = []
        for b in self.branches:
            lo, hi = self.alpha_range(b)
            if self.dim == 0:
                out.append((np.zeros(0), b))
            elif self.dim == 1 and self.chart is None:
                out += [
                    (np.array([a]), b)
                    for a in lo + (hi - lo) * np.arange(points_per_branch) / points_per_branch
                ]
            else:
                axes = [lo + (hi - lo) * np.arange(points_per_branch) / points_per_branch] * self.dim
                out += [(np.array(a), b) for a in np.stack(np.meshgrid(*axes), -1).reshape(-1, self.dim)]
        return out

    def feasible(self, theta) -> bool:
        """Whether a pose is within the joint limits and clear of every obstacle (r(θ) <= 0)."""
        return self.infeasibility(theta) <= 0.0

    def infeasibility(self, theta) -> float:
        """How far a pose is from :meth:`feasible`: the largest state-constraint residual max r(θ)
        clipped at 0 (rad past a joint limit, or the obstacle penalty's depth measure)."""
        r = evaluate(self._model.state_constraints, theta)[0].ravel()
        return float(max(np.max(r, initial=0.0), 0.0))

    def feasible_length(self, branch, samples: int = 720, *, limits: bool = True) -> float:
        """The length of α on a branch (n − m = 1) whose poses are :meth:`feasible`.

        Numeric: the traced segments whose two end poses are feasible [rad of joint motion];
        analytic: the share of ``samples`` equally spaced α with a feasible pose, times 2π.
        With ``limits=False`` every pose that exists counts (the analytic α out of reach do not).

        Raises:
            InvalidOptionError: n − m >= 2 (no lengths on a chart), or an unknown branch.
        """
        if self.dim != 1 or self.chart is not None:
            raise InvalidOptionError(
                "feasible_length needs a self-motion curve (n - m = 1), this manifold has dimension "
                f"{self.dim}" + (" on a chart" if self.chart is not None else "")
            )
        if branch not in self.branches:
            raise InvalidOptionError(f"unknown branch {branch!r}; choose one of: {self.branches}")
        if self.kind == "numeric":
            c = self.components[branch]
            if not limits:
                return c.length
            ok = np.array([self.feasible(p) for p in c.poses])
            return float(np.sum(np.diff(c.s)[ok & np.roll(ok, -1)]))
        lo, hi = self.alpha_range(branch)
        count = 0
        for a in lo + (hi - lo) * np.arange(samples) / samples:
            try:
                th = self.theta(a, branch)
                count += not limits or self.feasible(th)
            except PoseError:
                continue
        return float((hi - lo) * count / samples)

    def spread(
        self,
        count: int,
        samples: int | None = None,
        rng: int | np.random.Generator = 0,
        feasible_only: bool = True,
        **renamed,
    ) -> np.ndarray:
        """``count`` poses spread over all of Γ(x(t₀)) (every component, not one chart), (count, n).

        Random poses, uniform within the joint limits (revolute joints clipped to ±π; see
        :func:`~redres.model.tasks.kinematics.sample_box`), are projected onto Γ
        (:func:`~redres.model.tasks.kinematics.project_to_manifold`), revolute joints wrapped; with
        ``feasible_only`` only poses within the joint limits and clear of the obstacles are kept.
        From those (the problem's own θ(t₀) first, when it qualifies) a farthest-point subset is
        taken greedily: each next pose is the candidate farthest (joint distance, revolute joints
        modulo 2π) from the ones chosen. Deterministic for a given int ``rng``.

        Args:
            count: Number of poses wanted, >= 1.
            samples: Random joint samples to project; default max(400, 40·count).
            rng: Random state: an int seed or a ``numpy.random.Generator``.
            feasible_only: Keep only :meth:`feasible` poses.

        Returns:
            The poses [rad]; fewer than ``count`` rows when fewer distinct candidates were found.

        Raises:
            PoseError: No sample projected onto Γ (or none of them was feasible).
        """
        rng = _checks.renamed("spread", renamed, {"seed": "rng"}).get("rng", rng)
        count = _checks.integer("count", count, 1, InvalidOptionError)
        n = self.problem.n
        if samples is None:
            samples = max(400, 40 * count)
        samples = _checks.integer("samples", samples, 1, InvalidOptionError)
        lo, hi = sample_box(self.revolute, self.problem.joint_limits)
        found = []
        if self.reference is not None and (not feasible_only or self.feasible(self.reference)):
            found.append(self._wrap(self.reference))
        for s in _generator(rng).uniform(lo, hi, (samples, n)):
            try:
                th = self._wrap(self.project(s))
            except PoseError:
                continue
            if not feasible_only or self.feasible(th):
                found.append(th)
        if not found:
            raise PoseError(
                f"none of {samples} random poses projected onto x(t0) = {self.x0.tolist()}"
                + (" within the joint limits and clear of the obstacles" if feasible_only else ""),
                float("nan"),
                0.0,
            )
        P = np.array(found)
        chosen = [0]
        dist = np.linalg.norm(self._wrap(P - P[0]), axis=1)
        while len(chosen) < min(count, len(P)):
            k = int(dist.argmax())
            if dist[k] < 1e-9:  # only duplicates left
                break
            chosen.append(k)
            dist = np.minimum(dist, np.linalg.norm(self._wrap(P - P[k]), axis=1))
        return P[chosen]

    def __repr__(self) -> str:
        return f"SelfMotionManifold(kind={self.kind!r}, dim={self.dim}, branches={self.branches})"

    # -- analytic ----------------------------------------------------------------------------
    def _analytic(self, phi3: float, branch: int) -> np.ndarray:
        arm: PlanarArm = self.problem.robot  # type: ignore[assignment]
        l1, l2, l3 = arm.link_lengths
        w = self.x0 - arm.base - l3 * np.array([np.cos(phi3), np.sin(phi3)])
        c2 = (w @ w - l1**2 - l2**2) / (2 * l1 * l2)
        if abs(c2) > 1:
            raise PoseError(
                f"no pose with last-link angle alpha = {phi3:.6g} rad: the wrist is out of reach",
                float(np.sqrt(w @ w)),
                0.0,
            )
        t2 = branch * np.arccos(np.clip(c2, -1.0, 1.0))
        t1 = np.arctan2(w[1], w[0]) - np.arctan2(l2 * np.sin(t2), l1 + l2 * np.cos(t2))
        return self._wrap(np.array([t1, t2, phi3 - t1 - t2]))

    def project(self, theta) -> np.ndarray:
        """The pose on Γ nearest to ``theta`` to first order (Gauss–Newton, minimum norm), (n,).

        Raises:
            PoseError: The projection did not converge (a singular or unreachable pose).
        """
        return project_to_manifold(self.problem.kinematics, theta, self.problem.t0)

    # -- numeric -----------------------------------------------------------------------------
    def _first_pose(self, samples: int, rng) -> np.ndarray:
        """The first of ``samples`` random poses that projects onto Γ (feasible ones first)."""
        found = []
        for s in _generator(rng).uniform(*self._anywhere(), (samples, self.problem.n)):
            try:
                th = self._wrap(self.project(s))
            except PoseError:
                continue
            if self.feasible(th):
                return th
            found.append(th)
        if not found:
            raise PoseError(
                f"no pose on the task's start x(t0) = {self.x0.tolist()} found from {samples} random poses",
                float("nan"),
                0.0,
            )
        return found[0]

    def _wrap(self, theta) -> np.ndarray:
        return wrap(theta, self.revolute)

    def _anywhere(self) -> tuple[np.ndarray, np.ndarray]:
        """Where random start poses of the tracing are drawn: revolute joints over [−π, π] (Γ has
        parts outside the joint limits), prismatic joints within their limits."""
        return sample_box(self.revolute, self.problem.joint_limits, revolute_within_limits=False)

    def _null(self, theta, ref=None) -> np.ndarray:
        z = evaluate(self._model.null_basis, theta)[0].ravel()
        return -z if ref is not None and z @ ref < 0 else z

    def _trace(self, start: np.ndarray, step: float) -> _Component:
        poses, th, z = [start], start, self._null(start)
        total = 0.0
        for _ in range(int(200 * np.pi / step)):
            nxt = self.project(th + step * z)
            total += float(np.linalg.norm(nxt - th))
            z = self._null(nxt, z)
            th = nxt
            # closed when back at the start (modulo 2π), after leaving its neighbourhood
            if total > 4 * step and np.linalg.norm(self._wrap(th - start)) < 0.6 * step:
                break
            poses.append(th)
        else:
            raise PoseError("null-space continuation did not close the self-motion curve", 0.0, step)
        P = self._wrap(np.array(poses))
        seg = np.linalg.norm(self._wrap(np.roll(P, -1, axis=0) - P), axis=1)  # the last closes the curve
        return _Component(poses=P, s=np.concatenate([[0.0], np.cumsum(seg)]))

    def _trace_all(self, step: float, samples: int, rng) -> None:
        rng = _generator(rng)
        starts = [] if self.reference is None else [self.reference]
        starts += list(rng.uniform(*self._anywhere(), (samples, self.problem.n)))
        for s in starts:
            try:
                th = self._wrap(self.project(s))
            except PoseError:
                continue
            near = (np.linalg.norm(self._wrap(c.poses - th), axis=1).min() for c in self.components)
            if any(d < 3 * step for d in near):
                continue
            self.components.append(self._trace(th, step))

    def _on_component(self, alpha: float, branch: int) -> np.ndarray:
        c = self.components[branch]
        a = alpha % c.length
        k = int(np.searchsorted(c.s, a, side="right") - 1)
        k = min(k, len(c.poses) - 1)
        nxt = c.poses[(k + 1) % len(c.poses)]
        frac = (a - c.s[k]) / max(c.s[k + 1] - c.s[k], 1e-300)
        guess = c.poses[k] + frac * self._wrap(nxt - c.poses[k])
        return self._wrap(self.project(guess))


def idle_joints(manifold: SelfMotionManifold, rng, samples: int = 8) -> tuple[int, ...]:
    """The joints that do not move the task: their Jacobian column vanishes (below 1e-9 of the
    largest) at the reference pose and at ``samples`` random poses projected onto Γ. Their start
    value changes no cost but through the limits: stage 2 does not search along them."""
    pb = manifold.problem
    poses = [manifold.reference]
    for s in _generator(rng).uniform(-np.pi, np.pi, (samples, pb.n)):
        try:
            poses.append(manifold.project(s))
        except PoseError:
            continue
    norms = np.linalg.norm(pb.model.jacobians(np.array(poses)), axis=1)  # (K, n)
    idle = np.all(norms < 1e-9 * norms.max(axis=1, keepdims=True), axis=0)
    return tuple(int(i) for i in np.flatnonzero(idle))


def chart_basis(J: np.ndarray, idle: tuple[int, ...] = ()) -> np.ndarray:
    """Orthonormal rows, shape (n − m − len(idle), n), spanning null(J) at one pose without the
    directions of the ``idle`` joints: the chart of α.

    The columns of J are reordered greedily so that the first m are best conditioned (J_A),
    the columns of [−J_A⁻¹J_B; I] are orthonormalized by Gram–Schmidt and put back in joint order;
    with idle joints (whose unit vectors lie in null(J)), the part orthogonal to them is kept.
    """
    m, n = J.shape
    R, order = J.copy(), list(range(n))
    for k in range(m):
        j = k + int(np.argmax(np.linalg.norm(R[:, order[k:]], axis=0)))
        order[k], order[j] = order[j], order[k]
        q = R[:, order[k]] / max(np.linalg.norm(R[:, order[k]]), 1e-300)
        R = R - np.outer(q, q @ R)
    pivot = np.array(order)
    Jp = J[:, pivot]
    B = np.vstack([-np.linalg.solve(Jp[:, :m], Jp[:, m:]), np.eye(n - m)])[np.argsort(pivot)]
    rows: list[np.ndarray] = []
    for j in range(n - m):
        v = B[:, j]
        for q in rows:
            v = v - (q @ v) * q
        rows.append(v / np.linalg.norm(v))
    Z = np.array(rows)
    if not idle:
        return Z
    Z[:, list(idle)] = 0.0  # the null space less the idle joints' unit vectors, orthonormalized
    vt = np.linalg.svd(Z, full_matrices=False)[2]
    return vt[: n - m - len(idle)]
