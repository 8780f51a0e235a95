"""The Problem: an immutable, validated record of the paper's formulation (Section 2–3)."""

from __future__ import annotations

import dataclasses
import json
import threading
import warnings
from collections.abc import Callable, Hashable, Sequence
from dataclasses import InitVar, dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np

from ... import _checks
from ..._casadi import function_hash
from ...exceptions import InvalidProblemError, JointLimitWarning, PoseError
from ..robots import Robot
from ..symbolic.model import Model
from ..symbolic.sampling import SAMPLES_PER_INTERVAL, SAMPLES_WITH_ACCELERATIONS
from ..tasks.kinematics import TaskKinematics, project_to_manifold, task_kinematics
from ..tasks.task import Task
from ..world.capsule import Capsule
from ..world.obstacle import Obstacle
from .checks import (
    check_closed,
    check_pairing,
    check_path_span,
    check_task_finite,
    check_workspace,
    checked_directions,
    checked_grid,
    checked_volumes,
    grid_of,
    option_values,
    penalty_weights,
    pose_cost_function,
    weight_matrix,
)
from .resources import check_resources, resource_estimate
from .settings import Numerics, Penalties, group_fields, merge_group, penalties_of
from .summary import describe

__all__ = ["MAX_POSE_SHIFT", "Problem"]

#: Largest move [rad] (2-norm) of the projection of a given θ(t₀) onto Γ(x(t₀)): a pose that
#: had to move farther is not the pose that was given, and is refused.
MAX_POSE_SHIFT = 0.5


def _paper_alias(symbol: str, name: str) -> property:
    """``problem.<symbol>``, the paper's symbol of the field ``name``: deprecated (redres < 0.5)."""

    def get(self):
        warnings.warn(
            f"Problem.{symbol} is deprecated: read Problem.{name}", DeprecationWarning, stacklevel=2
        )
        return getattr(self, name)

    return property(get, doc=f"Deprecated: :attr:`{name}` (the paper's {symbol}).")


@dataclass(frozen=True, eq=False)
class Problem:
    r"""Everything the global redundancy-resolution problem needs (eqs. 11–15, 25, 28).

    The cost is :math:`Q^* = D + \int_{t_0}^{t_f} G^*\,dt` with

    .. math:: G^* = \tfrac12 g^T W g + k_h p(\theta) + \tfrac12 \textstyle\sum_i K_{t,i}
              \max(0, (A g - b)_i)^2,\qquad
              \dot\theta_{n+1} = \textstyle\sum_i \phi_i \max(0, r_i(\theta))^2,

    and :math:`D = \tfrac12 \Delta\theta^T K_f \Delta\theta + \tfrac12 k_f \Delta\theta_{n+1}^2`
    (periodic) or :math:`D = \tfrac12 k_f \Delta\theta_{n+1}^2` (natural), where
    :math:`\Delta` is the change from :math:`t_0` to :math:`t_f`.

    Args:
        robot: The manipulator (:class:`~redres.PlanarArm`, ...).
        task: The end-effector path; its dimension m must equal the robot's and be < n.
        theta0: The *default* initial pose θ(t₀) [rad], shape (n,), or None. Every solve takes
            ``theta0=`` and uses this one when it is not given; nothing built from the problem
            (its model, NLPs) depends on it. Within ``pose_tolerance`` of the task's start it is
            projected onto Γ(x(t₀)) by minimum-norm Newton steps; the Problem keeps the
            projected value (``theta0_given`` keeps the value given). Any sequence of n floats;
            kept as a read-only array.
        t0: Start time [s].
        tf: Final time [s], > t0.
        N: Number of control intervals, >= 1, and small enough that a direct solve is estimated
            to need at most :data:`~redres.model.problem.resources.MEMORY_LIMIT` bytes and its
            first 10 IPOPT iterations at most :data:`~redres.model.problem.resources.TIME_LIMIT`
            seconds (see :meth:`resource_estimate`); a larger N is refused before any work with
            the estimate in the message. None (the default): for a path from waypoints
            (:class:`~redres.PathTask`, or a pose or axis task on one) the least N that
            :meth:`PathTask.check_grid <redres.PathTask.check_grid>` accepts (its segments,
            corners and speed, :func:`~redres.model.problem.checks.grid_of`), else 100. A given
            N too coarse for such a path is kept with a :class:`~redres.GridWarning` naming the N
            it needs. Kept as the int.
        velocity_weight: W, symmetric positive definite, shape (n, n) (or (n,) for a diagonal).
        pose_weight: k_h >= 0.
        pose_cost: p(θ): a callable ``(robot, theta_sx) -> SX`` or a CasADi Function of θ;
            None means inverse manipulability (eq. 37). Kept as the Function of θ (n,) -> scalar.
        joint_limits: ``(lower, upper)`` [rad], shape (n,) each; None takes the robot's.
        velocity_limits: ``(lower, upper)`` [rad/s]; None takes the robot's.
        obstacles: Obstacles, each against a named robot point: a sequence of
            :class:`~redres.Obstacle`, one Obstacle, or None (none); kept as a tuple (with the
            automatic self-collision, if any, last).
        state_penalty_weights: φᵢ >= 0 of eq. 12, scalar or one per state constraint
            (upper joint limits, lower joint limits, then obstacles).
        velocity_penalty_weights: diag(K_t) >= 0 of eq. 15, scalar or shape (2n,)
            (upper rate limits, then lower).
        acceleration_limits: ``(lower, upper)`` joint accelerations [rad/s²] (m/s² for a
            prismatic joint), or None. URDFs carry none: take them from the arm's datasheet (e.g.
            Franka's Panda: ±[15, 7.5, 10, 12.5, 15, 20, 20] rad/s²) or the controller's limits.
            They are penalized like the rates (eq. 15 with q̈ for θ̇) and checked by the verdict at
            the sample instants; with ``hold="cubic"`` the accelerations are continuous.
        acceleration_penalty_weights: diag(K_a) >= 0, scalar or shape (2n,) (upper, then lower).
        periodic_weights: diag(K_f) >= 0 of eq. 25, scalar or shape (n,).
        state_terminal_weight: k_f >= 0 of eq. 28.
        boundary: ``"periodic"`` (the default): the cycle closes in positions *and* joint rates,
            ½ΔθᵀK_fΔθ + ½Δθ̇ᵀK_rΔθ̇ in D, so that a controller can repeat it; with the first-order
            hold of the controls Δθ̇ is the seam's control jump. ``"periodic-positions"``: the
            paper's periodic boundary (Table 1, eq. 25), the positions only (the rates may jump
            where the cycle restarts). ``"natural"``: no cycle.
        rate_periodic_weights: diag(K_r) >= 0 [cost·s²/rad²] of the joint-rate term at the seam,
            scalar or shape (n,); default 100: a jump of 1e-3 rad/s in one joint costs 5e-5.
        obstacle_penalty: The residual rᵢ(θ) of each obstacle in the state penalty (eq. 12):
            ``"depth"`` (the default), its penetration depth divided by ``obstacle_scale``,
            dimensionless, so that a penetration of the same share of the work cell costs the
            same on a 3 m arm and a 0.3 m wrist; ``"paper"``, the paper's distance measure
            R² − d² (eq. 38) in squared length units, for the obstacles that define it (spheres,
            segment obstacles). The verdict measures the depth in length units either way.
        obstacle_scale: ℓ > 0 [length units] of ``obstacle_penalty="depth"``; default
            :data:`OBSTACLE_SCALE_SHARE` times the robot's reach (:attr:`Robot.reach
            <redres.Robot.reach>`): 0.75 for the paper's arm (where R² − d² ≈ 2R·depth = 2.8·depth
            near its obstacle, depth/ℓ = 1.3·depth: the paper's weights mean about the same),
            0.099 m for the Panda. Kept as the float ℓ.
        hold: How the node controls are held between the nodes (:mod:`redres.model.symbolic.hold`):
            ``"linear"`` (the default; the joint rates are continuous, the accelerations jump at
            the nodes) or ``"cubic"`` (Catmull–Rom: the accelerations are continuous too, what a
            controller wants).
        substeps: RK4 steps per control interval of the integrator (default 1: a second one
            changes the paper example's Q* by less than 1e-6 relative).
        pose_tolerance: Largest accepted |f(θ0) − x(t0)| before projection [length units].
            Whatever the tolerance, a pose that the projection moves by more than
            :data:`MAX_POSE_SHIFT` rad (2-norm) is refused (:class:`~redres.PoseError`): it is
            not the pose that was given. A projected pose outside the joint limits is kept with
            a :class:`~redres.JointLimitWarning`.
        damping: λ >= 0 of the damped least-squares pseudoinverse J⁺ = Jᵀ(JJᵀ + λ²I)⁻¹ (0: the
            exact pseudoinverse of eq. 11). With λ > 0 the motion stays finite through
            singularities at the price of tracking errors near them.
        singularity_threshold: A Solution warns (:class:`~redres.SingularityWarning`) when
            det(JJᵀ) falls below this at a node, naming the first such time.
        capsules: The volumes of the robot's links (:class:`~redres.Capsule`), against which the
            world obstacles of :mod:`redres.model.world` act; None: the robot's own (read from
            a URDF's collision geometry), else none.
        self_collision: Keep the capsules apart (:class:`~redres.SelfCollision`): None (the
            default) on when a capsule has a radius, True, False, or the pairs by name. The
            automatic pairs warn with their estimate above
            :data:`~redres.model.world.self_collision.WARN_SELF_PAIRS` candidate pairs and are
            refused above :data:`~redres.model.world.self_collision.MAX_SELF_PAIRS`.
        null_directions: For n − m >= 2, the n − m joints (0-based, in order) whose directions,
            projected on null(J) and orthonormalized, are the null-space coordinates of the
            controls (:func:`redres.model.symbolic.null_space.null_space`); default (None) the choice best
            conditioned over the task's self-motion manifolds
            (:func:`redres.model.symbolic.null_space.null_directions`). A Solution warns when the chosen
            directions degenerate along its motion. Any sequence of ints; kept as a tuple.
        penalties: Deprecated (redres < 0.5): the penalty weights as one
            :class:`~redres.model.problem.settings.Penalties`; give them as the keywords above.
        numerics: substeps, pose_tolerance, damping, singularity_threshold and
            null_directions as one :class:`~redres.model.problem.settings.Numerics` (or a dict);
            read back as ``problem.numerics``.
    """

    robot: Robot
    task: Task
    theta0: np.ndarray | None = None
    t0: float = 0.0
    tf: float = 1.0
    N: int = None  # type: ignore[assignment]  # None: picked by grid_of (from the path, else 100)
    velocity_weight: Any = None
    pose_weight: float = 1.0
    pose_cost: Any = None
    joint_limits: Any = None
    velocity_limits: Any = None
    obstacles: tuple[Obstacle, ...] = ()
    state_penalty_weights: Any = 100.0
    velocity_penalty_weights: Any = 100.0
    acceleration_limits: Any = None
    acceleration_penalty_weights: Any = 100.0
    periodic_weights: Any = 1000.0
    state_terminal_weight: float = 1000.0
    boundary: Literal["periodic", "periodic-positions", "natural"] = "periodic"
    rate_periodic_weights: Any = 100.0
    obstacle_penalty: Literal["depth", "paper"] = "depth"
    obstacle_scale: Any = None
    substeps: int = 1
    hold: Literal["linear", "cubic"] = "linear"
    pose_tolerance: float = 1e-2
    damping: float = 0.0
    singularity_threshold: float = 1e-6
    null_directions: tuple[int, ...] | None = None
    capsules: Sequence[Capsule] | None = None
    self_collision: bool | Sequence[tuple[str, str]] | None = None
    penalties: InitVar[Penalties | dict | None] = None  # deprecated; read back by the property below
    numerics: Numerics | dict | None = field(default=None, repr=False)
    theta0_given: np.ndarray | None = field(init=False, repr=False)
    obstacle_pairs: tuple[tuple[str, ...], ...] = field(init=False, repr=False)
    kinematics: TaskKinematics = field(init=False, repr=False)

    def __post_init__(self, penalties):
        set_ = object.__setattr__
        defaults = {f.name: f.default for f in dataclasses.fields(self)}
        if penalties is not None:
            warnings.warn(
                "Problem(penalties=...) is deprecated: give the weights as keywords "
                "(state_penalty_weights=, velocity_penalty_weights=, periodic_weights=, ...)",
                DeprecationWarning,
                stacklevel=3,
            )
        for name, cls, group in (("penalties", Penalties, penalties), ("numerics", Numerics, self.numerics)):
            flat = {k: getattr(self, k) for k in group_fields(cls).values()}
            for k, value in merge_group(name, group, cls, flat, defaults).items():
                set_(self, k, value)
        check_pairing(self.robot, self.task)
        n = self.robot.n
        asked = self.N
        t0, tf, N, substeps = checked_grid(self.t0, self.tf, 1 if asked is None else asked, self.substeps)
        check_path_span(self.task, t0, tf)
        N = grid_of(self.task, t0, tf, None if asked is None else N)
        for k, value in zip(("t0", "tf", "N", "substeps"), (t0, tf, N, substeps), strict=True):
            set_(self, k, value)
        set_(self, "velocity_weight", weight_matrix(self.velocity_weight, n))
        set_(self, "pose_weight", _checks.scalar("pose_weight (k_h)", self.pose_weight, minimum=0))
        set_(self, "pose_cost", pose_cost_function(self.robot, self.pose_cost))
        jl = self.robot.joint_limits if self.joint_limits is None else self.joint_limits
        vl = self.robot.velocity_limits if self.velocity_limits is None else self.velocity_limits
        set_(self, "joint_limits", _checks.bounds("joint_limits", jl, n))
        set_(self, "velocity_limits", _checks.bounds("velocity_limits", vl, n))
        volumes = checked_volumes(
            self.robot, self.obstacles, self.capsules, self.self_collision, self.obstacle_penalty, self.N
        )
        for k, value in zip(("obstacles", "capsules", "obstacle_pairs"), volumes, strict=True):
            set_(self, k, value)
        for k, value in (penalty_weights(self) | option_values(self)).items():
            set_(self, k, value)
        set_(self, "kinematics", task_kinematics(self.robot, self.task))
        if self.null_directions is not None:
            set_(self, "null_directions", checked_directions(self.null_directions, self.n, self.m))
        check_resources(self.n, self.N, self.kinematics.jacobian.n_instructions())
        check_task_finite(self.task, self.t, self.t0, self.tf)
        check_workspace(self.robot, self.task, self.t0, self.tf, self.N)
        if self.closes_positions:
            check_closed(self.task, self.t0, self.tf)
        if self.theta0 is None:
            set_(self, "theta0_given", None)
        else:
            given = _checks.vector("theta0", self.theta0, n)
            set_(self, "theta0_given", given)
            set_(self, "theta0", self._project(given))
        set_(self, "numerics", Numerics(**{a: getattr(self, k) for a, k in group_fields(Numerics).items()}))

    # -- derived ----------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of joints."""
        return self.robot.n

    @property
    def m(self) -> int:
        """Task dimension."""
        return self.task.dim

    @property
    def h(self) -> float:
        """Length of one control interval [s]."""
        return (self.tf - self.t0) / self.N

    @property
    def t(self) -> np.ndarray:
        """The grid t₀ ... t_f, shape (N+1,)."""
        return np.linspace(self.t0, self.tf, self.N + 1)

    @property
    def state_constraint_names(self) -> tuple[str, ...]:
        """Names of the state constraints rᵢ(θ) <= 0, in the order of φ (eqs. 6–8): ``<joint>
        upper`` for each joint, then ``<joint> lower`` (by :attr:`Robot.joint_names`), then one per
        obstacle pair: the obstacle's name, with the pair's (``"table capsule forearm"``) where
        the obstacle has several."""
        names: list[str] = []
        if self.joint_limits is not None:
            names += [f"{k} upper" for k in self.robot.joint_names]
            names += [f"{k} lower" for k in self.robot.joint_names]
        for ob, pairs in zip(self.obstacles, self.obstacle_pairs, strict=True):
            names += [ob.name] if len(pairs) == 1 else [f"{ob.name} {p}" for p in pairs]
        return tuple(names)

    @property
    def samples_per_interval(self) -> int:
        """The instants per interval at which the verdict measures a motion and the hard constraints
        hold: :data:`~redres.model.symbolic.sampling.SAMPLES_PER_INTERVAL`, or
        :data:`~redres.model.symbolic.sampling.SAMPLES_WITH_ACCELERATIONS` with acceleration limits."""
        return SAMPLES_PER_INTERVAL if self.acceleration_limits is None else SAMPLES_WITH_ACCELERATIONS

    @property
    def closes_positions(self) -> bool:
        """Whether the cycle closes in positions (``boundary`` "periodic" or "periodic-positions")."""
        return self.boundary in ("periodic", "periodic-positions")

    @property
    def closes_rates(self) -> bool:
        """Whether the cycle closes in joint rates too (``boundary="periodic"``)."""
        return self.boundary == "periodic"

    @property
    def has_state_penalty(self) -> bool:
        """Whether θ_{n+1} can grow (some φᵢ > 0)."""
        return bool(np.any(self.state_penalty_weights > 0))

    @property
    def has_velocity_penalty(self) -> bool:
        """Whether the velocity-limit penalty of eq. 15 is on (some K_t > 0)."""
        return bool(np.any(self.velocity_penalty_weights > 0))

    # the paper's symbols: deprecated aliases of the fields (one spelling each in the API)
    W = _paper_alias("W", "velocity_weight")
    k_h = _paper_alias("k_h", "pose_weight")
    phi = _paper_alias("phi", "state_penalty_weights")
    K_t = _paper_alias("K_t", "velocity_penalty_weights")
    K_a = _paper_alias("K_a", "acceleration_penalty_weights")
    K_f = _paper_alias("K_f", "periodic_weights")
    K_r = _paper_alias("K_r", "rate_periodic_weights")
    k_f = _paper_alias("k_f", "state_terminal_weight")

    @cached_property
    def cost_floor(self) -> float:
        """A lower bound of every Q* of this problem: 0 when every term of the cost is >= 0 (k_h = 0,
        or the default pose cost 1/√det(JJᵀ) > 0), else −inf (a pose cost of the user's may be
        negative)."""
        default = function_hash(pose_cost_function(self.robot, None))
        return 0.0 if self.pose_weight == 0 or function_hash(self.pose_cost) == default else -np.inf

    @cached_property
    def model(self) -> Model:
        """The symbolic model, made once on first use and kept (it never depends on θ(t₀)), unless
        one was handed in first (:meth:`use_model`)."""
        return Model(self)

    @property
    def has_model(self) -> bool:
        """Whether this problem's model is made (or was handed in) already."""
        return "model" in self.__dict__

    def use_model(self, model: Model) -> Model:
        """Use ``model`` as this problem's model unless it has one already; returns the one in use.

        The compiled-kernel cache stores a problem's model with its kernels: a solver hands the
        restored one in here before anything builds one (:func:`redres.solvers.kernels.restore_model`).
        """
        return self.__dict__.setdefault("model", model)

    def start_pose(self, theta0=None) -> np.ndarray:
        """The initial pose θ(t₀) of a solve: ``theta0`` projected onto Γ(x(t₀)), or the default.

        Args:
            theta0: A pose [rad], shape (n,), within ``pose_tolerance`` of the task's start; None
                takes the problem's default ``theta0``.

        Returns:
            The pose on Γ(x(t₀)) [rad], shape (n,), read-only.

        Raises:
            InvalidProblemError: No pose was given and the problem has no default.
            PoseError: The pose is too far from the task's start.
        """
        if theta0 is None:
            if self.theta0 is None:
                raise InvalidProblemError(
                    "no initial pose: pass theta0= to the solve (or give Problem(theta0=...)); "
                    "redres.start_pose(problem, near=home) finds one on the task's start"
                )
            return self.theta0
        return self._project(_checks.vector("theta0", theta0, self.n))

    def replace(self, **changes) -> Problem:
        """A new Problem with some fields changed (validated again; ``theta0`` projected again).

        When only ``theta0`` changes, the new problem shares this one's model: nothing in the
        model depends on θ(t₀).
        """
        only_pose = set(changes) == {"theta0"}
        if "theta0" not in changes:
            changes["theta0"] = self.theta0_given
        if "obstacles" not in changes:  # the self-collision pairs follow the new capsules
            changes["obstacles"] = tuple(ob for ob in self.obstacles if not getattr(ob, "automatic", False))
        changes.setdefault("penalties", None)  # the deprecated group: not carried over
        changes.setdefault("numerics", None)  # the group follows the flat fields
        bad = set(changes) - {f.name for f in dataclasses.fields(self) if f.init} - {"penalties"}
        if bad:
            raise InvalidProblemError(f"Problem has no field(s) {sorted(bad)}")
        rows = {"obstacles", "capsules", "self_collision", "robot"} & set(changes)
        if rows and not only_pose and "state_penalty_weights" not in changes:
            return self._with_rows(changes)
        new = dataclasses.replace(self, **changes)
        if only_pose and "model" in self.__dict__:
            new.__dict__["model"] = self.model
        return new

    def _with_rows(self, changes: dict) -> Problem:
        """:meth:`replace` when the state constraints may change: each row kept (by its name in
        :attr:`state_constraint_names`) keeps its weight φ, a new row gets the largest φ of this
        problem (or the default where all are 0)."""
        phi = np.asarray(self.state_penalty_weights, float)
        fill = float(phi.max(initial=0.0)) or float(Problem.state_penalty_weights)
        new = dataclasses.replace(self, **changes, state_penalty_weights=fill)
        old = dict(zip(self.state_constraint_names, phi.tolist(), strict=True))
        if np.all(phi == fill) or not set(old) & set(new.state_constraint_names):
            return new
        weights = [old.get(name, fill) for name in new.state_constraint_names]
        return dataclasses.replace(self, **changes, state_penalty_weights=weights)

    def fingerprint(self) -> str:
        """A content hash of everything that changes a result, θ(t₀) excluded.

        Two problems with equal fingerprints have the same model: the same robot (its
        kinematics and orientation), task, grid, weights, limits, obstacles and options.
        """
        d = self.describe()
        d.pop("theta0")
        return function_hash(json.dumps(d, sort_keys=True))

    def resource_estimate(self, N: int | None = None) -> dict[str, float]:
        """A rough estimate of what one direct solve (IPOPT, multiple shooting) of the problem needs
        (:mod:`redres.model.problem.resources`: a linear model in N fitted to measurements).

        Args:
            N: The number of intervals to estimate for; default the problem's.

        Returns:
            ``{"memory": peak bytes, "iteration_time": seconds per IPOPT iteration,
            "solve_time": seconds of 10 IPOPT iterations}`` (the paper's example converges in
            9–10).
        """
        return resource_estimate(
            self.n, self.N if N is None else N, self.kinematics.jacobian.n_instructions()
        )

    def derived(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """A value made from this problem once and kept with it: ``build()`` on the first call
        with ``key`` (threads wait for it), the same object after. What a solver derives from the
        problem without its model (:mod:`redres.solvers.screening`: its screened problems, the
        clearances of its pairs); a :meth:`replace` starts afresh, a pickle leaves it out."""
        lock = self.__dict__.setdefault("_derived_lock", threading.RLock())
        with lock:
            store = self.__dict__.setdefault("_derived", {})
            if key not in store:
                store[key] = build()
            return store[key]

    def __getstate__(self) -> dict:
        """Pickle without the cached model (it holds CasADi MX graphs) and the derived values; a
        worker rebuilds them."""
        state = dict(self.__dict__)
        for k in ("model", "_derived", "_derived_lock"):
            state.pop(k, None)
        return state

    def describe(self) -> dict:
        """A JSON-able summary of the problem's numbers (for reports and saved files;
        :func:`~redres.model.problem.summary.describe`)."""
        return describe(self)

    # -- helpers ----------------------------------------------------------------
    def task_error(self, theta, t: float) -> np.ndarray:
        """The task error x_d(t) − f(θ), shape (m,): position, and for a :class:`PoseTask` also the
        orientation error ½ vee(R_d Rᵀ − R R_dᵀ) (≈ the rotation vector from R to R_d, base frame)."""
        return np.array(self.kinematics.error(np.asarray(theta, float), t), dtype=float).ravel()

    def task_jacobian(self, theta) -> np.ndarray:
        """The task Jacobian, shape (m, n): ∂f/∂θ, or the geometric [J_p; J_ω] for a PoseTask."""
        return np.array(self.kinematics.jacobian(np.asarray(theta, float)), dtype=float)

    def _project(self, theta: np.ndarray) -> np.ndarray:
        """Minimum-norm Newton projection of θ onto Γ(x(t₀)), read-only."""
        x0 = self.task.position(self.t0)
        dist = float(np.linalg.norm(self.task_error(theta, self.t0)))
        if dist > self.pose_tolerance:
            raise PoseError(
                f"theta0 puts the end effector {dist:.4g} from the task start x(t0) = {x0.tolist()} "
                f"(tolerance {self.pose_tolerance}); find a pose on the task's start with "
                "redres.inverse_kinematics(robot, x0) or redres.start_pose(problem, near=home), "
                "or raise pose_tolerance",
                dist,
                self.pose_tolerance,
            )
        th = project_to_manifold(self.kinematics, theta, self.t0, tol=1e-13, max_iter=50, accept=1e-10)
        shift = float(np.linalg.norm(th - theta))
        if shift > MAX_POSE_SHIFT:
            raise PoseError(
                f"theta0 is {dist:.4g} from the task start x(t0) = {x0.tolist()}, but its projection onto "
                f"the poses on the task's start moved it by {shift:.4g} rad (limit MAX_POSE_SHIFT = "
                f"{MAX_POSE_SHIFT} rad), to {np.round(th, 4).tolist()}: that is not the pose given; "
                "find a pose on the task's start with redres.start_pose(problem, near=theta0) and pass it",
                shift,
                MAX_POSE_SHIFT,
            )
        if self.joint_limits is not None:
            lo, hi = self.joint_limits
            out = np.flatnonzero((th < lo) | (th > hi))
            if out.size:
                i = int(out[0])
                warnings.warn(
                    JointLimitWarning(
                        f"theta0 is outside the joint limits: {self.robot.joint_names[i]} at {th[i]:.6g} "
                        f"rad, limits [{lo[i]:.6g}, {hi[i]:.6g}] ({out.size} joint(s) out); the motion "
                        "starts infeasible"
                    ),
                    stacklevel=4,
                )
        return _checks.frozen(th)

    def __repr__(self) -> str:
        th0 = None if self.theta0 is None else np.round(self.theta0, 4).tolist()
        return (
            f"Problem(robot={self.robot!r}, task={self.task!r}, N={self.N}, "
            f"boundary={self.boundary!r}, theta0={th0})"
        )


def _penalties(problem: Problem) -> Penalties:
    """``problem.penalties``: deprecated (redres < 0.5), the penalty weights as one group."""
    warnings.warn(
        "Problem.penalties is deprecated: read the weights' own fields (problem.state_penalty_weights, ...)",
        DeprecationWarning,
        stacklevel=2,
    )
    return penalties_of({k: getattr(problem, k) for k in group_fields(Penalties).values()})


# the InitVar ``penalties`` is the deprecated keyword; reading it back is this property
setattr(Problem, "penalties", property(_penalties, doc="Deprecated: the penalty weights, one group."))  # noqa: B010
