"""The checks of a :class:`~redres.Problem`'s fields: the robot and task paired, the grid, the
weights and penalties, the obstacles and capsules, the pose cost, the task finite, inside the
workspace and closed where the boundary conditions need it.

Each function takes the fields it checks and returns the stored values (or raises
:class:`~redres.exceptions.InvalidProblemError` naming the field and what is allowed); the
:class:`~redres.Problem` stores them in its ``__post_init__``.
"""

from __future__ import annotations

import dataclasses
import warnings
import weakref
from typing import Any, Protocol

import casadi as ca
import numpy as np

from ... import _checks
from ...exceptions import GridWarning, InvalidProblemError, PathSpanWarning, StaticContactWarning
from ..robots import PlanarArm, Robot, SerialChain
from ..symbolic.hold import HOLDS
from ..tasks.path import waypoint_path
from ..tasks.task import AxisTask, PoseTask, Task
from ..world.capsule import Capsule, capsules_of
from ..world.obstacle import Obstacle, Solid
from ..world.self_collision import SelfCollision, candidate_pairs, check_pair_count

__all__ = [
    "BOUNDARY_CONDITIONS",
    "DEFAULT_N",
    "GRID_TOLERANCE",
    "MAX_PATH_STEP",
    "MIN_PATH_N",
    "OBSTACLE_PENALTIES",
    "OBSTACLE_SCALE_SHARE",
    "GivenFields",
    "check_closed",
    "check_pairing",
    "check_path_span",
    "check_task_finite",
    "check_workspace",
    "checked_directions",
    "checked_grid",
    "checked_volumes",
    "grid_of",
    "inverse_manipulability",
    "obstacle_tuple",
    "option_values",
    "penalty_weights",
    "pose_cost_function",
    "weight_matrix",
]

BOUNDARY_CONDITIONS = ("periodic", "periodic-positions", "natural")
OBSTACLE_PENALTIES = ("depth", "paper")
#: The default obstacle scale ℓ is this share of the robot's reach (see ``Problem.obstacle_scale``).
OBSTACLE_SCALE_SHARE = 0.1


class GivenFields(Protocol):
    """The fields of a :class:`~redres.Problem` that :func:`penalty_weights` and :func:`option_values`
    check, as given (the robot and the state-constraint rows checked already)."""

    @property
    def robot(self) -> Robot: ...
    @property
    def state_constraint_names(self) -> tuple[str, ...]: ...
    @property
    def state_penalty_weights(self) -> Any: ...
    @property
    def velocity_penalty_weights(self) -> Any: ...
    @property
    def velocity_limits(self) -> Any: ...
    @property
    def acceleration_limits(self) -> Any: ...
    @property
    def acceleration_penalty_weights(self) -> Any: ...
    @property
    def periodic_weights(self) -> Any: ...
    @property
    def state_terminal_weight(self) -> Any: ...
    @property
    def boundary(self) -> Any: ...
    @property
    def hold(self) -> Any: ...
    @property
    def rate_periodic_weights(self) -> Any: ...
    @property
    def obstacle_penalty(self) -> Any: ...
    @property
    def obstacle_scale(self) -> Any: ...
    @property
    def pose_tolerance(self) -> Any: ...
    @property
    def damping(self) -> Any: ...
    @property
    def singularity_threshold(self) -> Any: ...


def inverse_manipulability(robot: Robot, theta: ca.SX) -> ca.SX:
    r"""The paper's pose cost (eq. 37): :math:`p(\theta) = 1/\sqrt{\det(J J^T)}`.

    Guarded: det(JJᵀ) is floored at 1e-12, so p stays finite (<= 1e6) at a singularity.
    """
    J = robot.jacobian(theta)
    return 1.0 / ca.sqrt(ca.fmax(ca.det(J @ J.T), 1e-12))


def check_pairing(robot, task) -> None:
    """Refuse a robot or task that is not a redres one, a task whose dimension m does not match the
    robot's end effector (a pose or axis task needs a spatial robot with an orientation), or a
    robot that is not redundant for it (m >= n)."""
    if not isinstance(robot, Robot):
        raise InvalidProblemError(f"robot must be a redres Robot, got {type(robot).__name__}")
    if not isinstance(task, Task):
        raise InvalidProblemError(f"task must be a redres Task, got {type(task).__name__}")
    n, m = robot.n, task.dim
    if isinstance(task, (PoseTask, AxisTask)):
        if robot.dim != 3 or robot.rotation(ca.SX.sym("q", n)) is None:
            raise InvalidProblemError(
                f"a {type(task).__name__} needs a spatial robot with an orientation (SerialChain)"
            )
    elif m != robot.dim:
        raise InvalidProblemError(
            f"task dimension {m} does not match the robot's end effector dimension {robot.dim}"
        )
    if m >= n:
        raise InvalidProblemError(f"the robot must be redundant: n = {n} joints for an m = {m} task")


def checked_grid(t0, tf, N, substeps) -> tuple[float, float, int, int]:
    """``(t0, tf, N, substeps)`` checked: finite times with tf > t0, integers N, substeps >= 1."""
    t0 = _checks.scalar("t0", t0)
    tf = _checks.scalar("tf", tf)
    if tf <= t0:
        raise InvalidProblemError(f"tf must be > t0, got t0 = {t0}, tf = {tf}")
    return t0, tf, _checks.integer("N", N, 1), _checks.integer("substeps", substeps, 1)


#: N of a Problem whose task is not a path from waypoints when none is given (the paper's grid).
DEFAULT_N = 100
#: The drift estimate [length units] of :meth:`PathTask.check_grid <redres.PathTask.check_grid>`
#: that a Problem's grid may leave on its path: a tenth of the verdict's default tracking tolerance
#: (``Tolerances().tracking`` = 1e-3), the rest for the arm's own integration error.
GRID_TOLERANCE = 1e-4
#: The least N picked for a path from waypoints (a short smooth path needs fewer intervals to
#: integrate, but its self-motion still wants some).
MIN_PATH_N = 20
#: The longest interval [s] picked for a path from waypoints: the arm's own RK4 error follows h⁴
#: (the Panda at 0.1 m/s tracks a line to 0.9 mm at h = 0.45 s, to 1e-7 m at h = 0.09 s).
MAX_PATH_STEP = 0.1
#: The grids (t0, tf, N) each path was warned about already (once per path and grid: a Problem's
#: ``replace`` and a search's many problems on the same path do not repeat it).
_WARNED: weakref.WeakKeyDictionary[Any, set[tuple[float, float, int]]] = weakref.WeakKeyDictionary()
#: The windows (t0, tf) each open path was warned about ending early already (:func:`check_path_span`).
_SHORT_WARNED: weakref.WeakKeyDictionary[Any, set[tuple[float, float]]] = weakref.WeakKeyDictionary()


def grid_of(task: Task, t0: float, tf: float, N: int | None) -> int:
    """The Problem's N: given, checked against the task's path; None, picked from the path.

    For a task made from waypoints (:func:`~redres.model.tasks.path.waypoint_path`) ``N=None``
    picks the least N >= :data:`MIN_PATH_N`, with intervals of at most :data:`MAX_PATH_STEP`,
    whose integration error :meth:`PathTask.check_grid <redres.PathTask.check_grid>` accepts
    (``segments=False``: the drift a motion's tracking follows; a straight run of dense
    waypoints needs no interval per waypoint) at the smaller of its own tolerance (1e-5 of the
    path's length) and :data:`GRID_TOLERANCE` (:meth:`PathTask.grid_size
    <redres.PathTask.grid_size>`); for any other task it is :data:`DEFAULT_N`. A given N that
    check_grid refuses at :data:`GRID_TOLERANCE` is kept with a :class:`~redres.GridWarning`
    naming the N that the path needs (once per path and grid).

    Args:
        task: The task.
        t0: Start time [s] (checked).
        tf: Final time [s] (checked, > t0).
        N: The given number of intervals (checked), or None.

    Returns:
        N.
    """
    path = waypoint_path(task)
    if path is None:
        return DEFAULT_N if N is None else N
    if N is None:
        tol = min(1e-5 * path.length, GRID_TOLERANCE)
        least = max(MIN_PATH_N, int(np.ceil((tf - t0) / MAX_PATH_STEP - 1e-9)))
        return path.grid_size(t0, tf, tol, minimum=least, segments=False)
    warned = _WARNED.setdefault(path, set())
    if (t0, tf, N) in warned:
        return N
    msgs = path.check_grid(t0, tf, N, GRID_TOLERANCE, segments=False)
    warned.add((t0, tf, N))
    if msgs:
        need = path.grid_size(t0, tf, GRID_TOLERANCE, minimum=N, segments=False)
        warnings.warn(
            GridWarning(
                f"N = {N} is too coarse for the path {path.name!r} on [{t0:g}, {tf:g}] s "
                f"(PathTask.check_grid at {GRID_TOLERANCE:g}): {'; '.join(msgs)}. It needs N >= {need} "
                "(N=None picks one from the path)"
            ),
            stacklevel=4,
        )
    return N


def penalty_weights(problem: GivenFields) -> dict[str, Any]:
    """The penalty weights φ, K_t, K_a, K_f, k_f, K_r and the acceleration limits, checked against
    the problem's constraints (its state-constraint rows, velocity and acceleration limits), with
    the ``boundary`` and ``hold`` options; by field name."""
    n = problem.robot.n
    out: dict[str, Any] = {}
    out["state_penalty_weights"] = _checks.weights(
        "state_penalty_weights (phi)", problem.state_penalty_weights, len(problem.state_constraint_names)
    )
    K_t = problem.velocity_penalty_weights
    if problem.velocity_limits is None and np.ndim(K_t) and np.size(K_t):
        raise InvalidProblemError(
            f"velocity_penalty_weights (K_t) has {np.size(K_t)} entries, but "
            "the problem has no velocity limits (neither velocity_limits= nor the robot's), so there "
            "is no rate penalty to weigh: give velocity_limits=(lower, upper) or a scalar K_t"
        )
    out["velocity_penalty_weights"] = _checks.weights(
        "velocity_penalty_weights (K_t)", K_t, 2 * n if problem.velocity_limits is not None else 0
    )
    accel = _checks.bounds("acceleration_limits", problem.acceleration_limits, n)
    out["acceleration_limits"] = accel
    K_a = problem.acceleration_penalty_weights
    if accel is not None and np.size(K_a) == 0:
        K_a = 100.0  # limits added by replace(): the default
    out["acceleration_penalty_weights"] = _checks.weights(
        "acceleration_penalty_weights (K_a)", K_a, 2 * n if accel is not None else 0
    )
    out["periodic_weights"] = _checks.weights("periodic_weights (K_f)", problem.periodic_weights, n)
    out["state_terminal_weight"] = _checks.scalar(
        "state_terminal_weight (k_f)", problem.state_terminal_weight, minimum=0
    )
    _checks.choice("boundary", problem.boundary, BOUNDARY_CONDITIONS)
    _checks.choice("hold", problem.hold, HOLDS)
    out["rate_periodic_weights"] = _checks.weights(
        "rate_periodic_weights (K_r)", problem.rate_periodic_weights, n
    )
    return out


def option_values(problem: GivenFields) -> dict[str, Any]:
    """The obstacle penalty and scale ℓ (default :data:`OBSTACLE_SCALE_SHARE` of the robot's
    reach), the pose tolerance, damping and singularity threshold checked; by field name."""
    _checks.choice("obstacle_penalty", problem.obstacle_penalty, OBSTACLE_PENALTIES)
    scale = (
        OBSTACLE_SCALE_SHARE * problem.robot.reach
        if problem.obstacle_scale is None
        else problem.obstacle_scale
    )
    return {
        "obstacle_scale": _checks.positive("obstacle_scale", scale),
        "pose_tolerance": _checks.scalar("pose_tolerance", problem.pose_tolerance, minimum=0),
        "damping": _checks.scalar("damping", problem.damping, minimum=0),
        "singularity_threshold": _checks.scalar(
            "singularity_threshold", problem.singularity_threshold, minimum=0
        ),
    }


def checked_volumes(
    robot: Robot, obstacles, capsules, self_collision, obstacle_penalty: str, N: int = 1
) -> tuple[tuple[Obstacle, ...], tuple[Capsule, ...], tuple[tuple[str, ...], ...]]:
    """``(obstacles, capsules, pairs)``: the obstacles (and the self-collision pairs) checked against
    the robot and the capsules, and each obstacle's pair names.

    The automatic self-collision is estimated first (its candidate pairs, on a grid of N
    intervals): refused or warned about with the estimate (:func:`check_pair_count`)."""
    obstacles = obstacle_tuple(obstacles)
    for ob in obstacles:
        if not isinstance(ob, Obstacle):
            raise InvalidProblemError(f"obstacles must be redres Obstacles, got {type(ob).__name__}")
        ob.check(robot)
    capsules = capsules_of(capsules, robot)
    own = self_collision
    if own is None:  # on by default where the links have volumes
        own = any(c.radius > 0 for c in capsules)
    for ob in obstacles:  # a SelfCollision() of the user's, its pairs the automatic ones
        if isinstance(ob, SelfCollision) and ob.pairs is None:
            check_pair_count(capsules, len(candidate_pairs(robot, capsules)), N)
    if own is not False and not any(isinstance(ob, SelfCollision) for ob in obstacles):
        if own is True:
            check_pair_count(capsules, len(candidate_pairs(robot, capsules)), N)
        sc = SelfCollision(pairs=None if own is True else own, automatic=True)
        if sc.pair_names(robot, capsules):
            obstacles += (sc,)
    kept = (without_static_pairs(robot, ob, capsules) for ob in obstacles)
    obstacles = tuple(ob for ob in kept if ob is not None)
    pairs = tuple(ob.pair_names(robot, capsules) for ob in obstacles)
    if obstacle_penalty == "paper" and not all(ob.paper_measure for ob in obstacles):
        bad = [ob.name for ob in obstacles if not ob.paper_measure]
        raise InvalidProblemError(
            f"obstacle_penalty='paper' (R² − d²) is defined for spheres against robot points; {bad} "
            "are not: use obstacle_penalty='depth'"
        )
    return obstacles, capsules, pairs


#: Random poses (within the joint limits, ±π without) at which a world obstacle's distance to each
#: capsule is measured to find the pairs no joint changes.
STATIC_SAMPLES = 64


def without_static_pairs(robot: Robot, ob: Obstacle, capsules: tuple[Capsule, ...]) -> Obstacle | None:
    """``ob`` without the capsules whose distance to it no joint changes (a base fixed to the
    world; a UR shoulder, which turns about the vertical axis over its table): the same at
    :data:`STATIC_SAMPLES` random poses to 1e-9. An obstacle against all capsules leaves them out,
    with a :class:`~redres.StaticContactWarning` where it overlaps one (a base on its table), and
    None if no capsule is left; one that names an overlapping static capsule in ``links`` is
    refused (that pair can never be met)."""
    if not isinstance(ob, Solid) or ob.paper_measure:
        return ob
    caps = ob.applies_to(capsules)
    if not caps:
        return ob
    th = ca.SX.sym("theta", robot.n)
    lo, hi = np.full(robot.n, -np.pi), np.full(robot.n, np.pi)
    if robot.joint_limits is not None:
        lo = np.where(np.isfinite(robot.joint_limits[0]), robot.joint_limits[0], -np.pi)
        hi = np.where(np.isfinite(robot.joint_limits[1]), robot.joint_limits[1], np.pi)
    poses = np.random.default_rng(0).uniform(lo, hi, (STATIC_SAMPLES, robot.n))
    f = ca.Function("distances", [th], [-ob.penetration(robot, th, caps)])
    d = np.array(f.map(STATIC_SAMPLES)(poses.T), float).reshape(len(caps), STATIC_SAMPLES)
    fixed = np.ptp(d, axis=1) <= 1e-9 * (1.0 + np.abs(d).max(axis=1))
    static = {c.name: float(d[i, 0]) for i, c in enumerate(caps) if fixed[i]}
    if not static:
        return ob
    overlap = {k: -dk for k, dk in static.items() if dk <= 0}
    if ob.links is not None:
        if overlap:
            k, depth = next(iter(overlap.items()))
            raise InvalidProblemError(
                f"{ob.name} overlaps capsule {k} by {depth:.4g} at every pose (no joint changes that "
                f"distance): leave {k} out of its links"
            )
        return ob
    for k, depth in overlap.items():
        warnings.warn(
            f"{ob.name} overlaps capsule {k} by {depth:.4g} at every pose (no joint changes that "
            f"distance, as a base on its table): that pair is left out; give {ob.name} links= to "
            "choose its capsules",
            StaticContactWarning,
            stacklevel=6,
        )
    moving = tuple(c.name for c in caps if c.name not in static)
    return dataclasses.replace(ob, links=moving) if moving else None  # type: ignore[type-var]


def checked_directions(dirs, n: int, m: int) -> tuple[int, ...]:
    """``null_directions`` checked: n − m >= 2 distinct joint indices in 0..n−1."""
    r = n - m
    if r < 2:
        raise InvalidProblemError(
            f"null_directions are chosen only for n - m >= 2; this problem has n - m = {r} "
            "(its null-space coordinate is the cofactor vector of J)"
        )
    try:
        out = tuple(int(d) for d in dirs)
        exact = all(int(d) == d and not isinstance(d, bool) for d in dirs)
    except (TypeError, ValueError):
        out, exact = (), False
    if not exact or len(out) != r or len(set(out)) != r or not all(0 <= d < n for d in out):
        raise InvalidProblemError(
            f"null_directions must be n - m = {r} distinct joint indices in 0..{n - 1}, got {dirs!r}"
        )
    return out


def check_task_finite(task: Task, t: np.ndarray, t0: float, tf: float) -> None:
    """Refuse a task whose x(t) or ẋ(t) (or R_d(t)) is not finite at a grid time ``t``."""
    parts = [("position x(t)", task.position(t)), ("velocity ẋ(t)", task.velocity(t))]
    if isinstance(task, PoseTask):
        R = np.array(task.rotation_function.map(t.size)(t[None, :]), dtype=float).reshape(3, t.size, 3)
        parts.append(("rotation R_d(t)", R.transpose(1, 0, 2).reshape(t.size, 9)))
    for what, values in parts:
        bad = _checks.nonfinite_rows(values)
        if bad.size:
            k = int(bad[0])
            raise InvalidProblemError(
                f"the task {task!r} is not finite: its {what} at t = {t[k]:.6g} s is "
                f"{np.round(values[k], 6).tolist()} ({bad.size} of the {t.size} grid times); a task "
                f"must be finite on [t0, tf] = [{t0:g}, {tf:g}]"
            )


def check_path_span(task: Task, t0: float, tf: float) -> None:
    """Refuse a window [t0, tf] that runs past either end of an open path from waypoints (it would
    be extrapolated beyond its first or last waypoint), and warn (:class:`~redres.PathSpanWarning`)
    when it ends before the path does, naming how many waypoints it tracks."""
    path = waypoint_path(task)
    if path is None or path.closed:
        return
    start, end = float(path.knot_times[0]), float(path.knot_times[-1])
    eps = 1e-9 * max(1.0, abs(end - start))
    if t0 < start - eps or tf > end + eps:
        late = tf > end + eps
        t, which = (tf, "last") if late else (t0, "first")
        beyond = task.position(np.array([t]))[0] - path.waypoints[-1 if late else 0]
        gap = float(np.linalg.norm(beyond))
        raise InvalidProblemError(
            f"[t0, tf] = [{t0:g}, {tf:g}] s runs past the open path, which runs from t = {start:g} to "
            f"{end:g} s: at t = {t:g} s it would be extrapolated {gap:.4g} beyond its {which} waypoint; "
            + (
                f"give tf <= {end:g} (the path's end: its period= is its duration)"
                if late
                else f"give t0 >= {start:g}"
            )
        )
    warned = _SHORT_WARNED.setdefault(path, set())
    if tf < end - eps and (t0, tf) not in warned:
        warned.add((t0, tf))  # once per path and window (a search makes many problems on it)
        tracked = int(np.count_nonzero(np.asarray(path.knot_times) <= tf + eps))
        warnings.warn(
            f"tf = {tf:g} s ends before the open path does (t = {end:g} s): the problem tracks "
            f"{tracked} of its {len(path.knot_times)} waypoints; give tf = {end:g} for all of them",
            PathSpanWarning,
            stacklevel=4,
        )


def check_workspace(robot: Robot, task: Task, t0: float, tf: float, N: int) -> None:
    """Refuse a task that leaves the arm's reach, naming the first such time.

    A planar arm: its reachable annulus. A serial chain of rotational joints
    (:attr:`~redres.Robot.revolute` all): the ball about its first joint's origin (which no joint
    moves) whose radius is the sum of the distances between consecutive joint origins and to the
    end effector — each fixed, as both ends sit on one link, so by the triangle inequality no
    pose reaches farther. That bound is loose (the Panda reaches 0.95 m of its 1.09), so only a
    task clearly out of reach is refused; :func:`~redres.start_pose` finds the others.
    """
    bound = _reach_ball(robot)
    if bound is None:
        return
    center, r_in, r_out, what = bound
    # 20 samples per interval, at most 200 001 (bounded: 20N + 1 at a very large N takes seconds and GB)
    ts = np.linspace(t0, tf, max(N + 1, min(20 * N + 1, 200_001)))
    d = np.linalg.norm(task.position(ts)[:, : center.size] - center, axis=1)
    bad = np.flatnonzero((d > r_out * (1 + 1e-12)) | (d < r_in * (1 - 1e-12)))
    if bad.size:
        k = int(bad[0])
        reaches = (
            f"[{r_in:.6g}, {r_out:.6g}]"
            if r_in > 0
            else f"at most {r_out:.6g} (the sum of its links' lengths)"
        )
        raise InvalidProblemError(
            f"the task leaves the workspace at t = {ts[k]:.6g} s: the end effector would be "
            f"{d[k]:.6g} from {what}, the arm reaches {reaches}"
        )


def _reach_ball(robot: Robot) -> tuple[np.ndarray, float, float, str] | None:
    """(center, inner radius, outer radius, what the center is) of the region the end effector
    stays in (see :func:`check_workspace`), or None when none is known."""
    if isinstance(robot, PlanarArm):
        r_in, r_out = robot.workspace_radii
        return np.asarray(robot.base, float), float(r_in), float(r_out), "the base"
    names = [f"joint{i}" for i in range(1, robot.n + 1)]
    if (
        not isinstance(robot, SerialChain)
        or not robot.revolute.all()
        or not set(names) <= set(robot.point_names)
    ):
        return None
    zero = np.zeros(robot.n)
    chain = np.array([robot.point(nm, zero) for nm in [*names, robot.end_effector]], float)
    reach = float(np.linalg.norm(np.diff(chain, axis=0), axis=1).sum())
    return chain[0], 0.0, reach, "its first joint"


def check_closed(task: Task, t0: float, tf: float) -> None:
    """Refuse a task that does not return to its start at tf (position, and the orientation of a
    pose task or the direction of an axis task): periodic boundary conditions need a closed one."""
    gap = np.linalg.norm(task.position(tf) - task.position(t0))
    if isinstance(task, PoseTask):
        gap += np.linalg.norm(task.rotation(tf) - task.rotation(t0))
    if isinstance(task, AxisTask):
        gap += np.linalg.norm(task.direction(tf) - task.direction(t0))
    if gap > 1e-9 * max(1.0, np.abs(task.position(t0)).max()):
        raise InvalidProblemError(
            f"periodic boundary conditions need a closed task: |x(tf) - x(t0)| = {gap:.3g}; "
            "make tf - t0 a period of the task or use boundary='natural'"
        )


def pose_cost_function(robot: Robot, pc) -> ca.Function:
    """``pose_cost=`` as a CasADi Function θ (n,) → p(θ) scalar: a Function as given (checked), a
    callable ``(robot, theta) -> expression`` applied to an SX symbol, or None for
    :func:`inverse_manipulability`."""
    th = ca.SX.sym("theta", robot.n)
    if isinstance(pc, ca.Function):
        if pc.n_in() != 1 or pc.size1_in(0) != robot.n or pc.numel_out(0) != 1:
            raise InvalidProblemError("pose_cost Function must map theta (n,) to a scalar")
        return pc
    fn = inverse_manipulability if pc is None else pc
    if not callable(fn):
        raise InvalidProblemError(f"pose_cost must be callable or a casadi Function, got {pc!r}")
    try:
        expr = fn(robot, th)
    except Exception as e:  # the user's expression: report what failed
        raise InvalidProblemError(
            f"pose_cost(robot, theta) failed on a CasADi symbol: {type(e).__name__}: {e}"
        ) from e
    # θ is an SX symbol: an expression of it is SX (an MX cannot be one, nor be made an SX)
    if not isinstance(expr, (ca.SX, ca.DM, float, int)) or ca.SX(expr).numel() != 1:
        raise InvalidProblemError("pose_cost(robot, theta) must return a scalar CasADi expression")
    return ca.Function("p", [th], [expr], ["theta"], ["p"])


def obstacle_tuple(value) -> tuple:
    """``obstacles=`` as a tuple: None is (), one Obstacle is (obstacle,)."""
    if value is None:
        return ()
    if isinstance(value, Obstacle):
        return (value,)
    try:
        return tuple(value)
    except TypeError as e:
        raise InvalidProblemError(
            f"obstacles must be an Obstacle, a sequence of Obstacles or None, got {type(value).__name__}"
        ) from e


def weight_matrix(value, n: int) -> np.ndarray:
    """``velocity_weight=`` as the (n, n) matrix W, read-only: the identity for None, a diagonal
    from a vector; symmetric positive definite."""
    if value is None:
        return _checks.frozen(np.eye(n))
    a = np.asarray(value, dtype=float)
    if a.ndim == 1:
        a = np.diag(_checks.vector("velocity_weight", a, n))
    if a.shape != (n, n):
        raise InvalidProblemError(f"velocity_weight (W) must be {n}x{n}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InvalidProblemError("velocity_weight (W) must be finite")
    if not np.allclose(a, a.T, atol=1e-12):
        raise InvalidProblemError("velocity_weight (W) must be symmetric")
    low = np.linalg.eigvalsh(a).min()
    if low <= 0:
        raise InvalidProblemError(f"velocity_weight (W) must be positive definite; min eigenvalue {low:.3g}")
    return _checks.frozen(a.copy())
