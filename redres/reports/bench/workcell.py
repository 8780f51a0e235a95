"""``redres bench`` section ``workcell``: Cartesian-path benchmark cases at their scale, checked
by an independent computation.

The cases are built the way a public Cartesian-path benchmark for 7-dof arms poses them (not from
redres's examples): the arm from example-robot-data's URDF with capsules fitted to its collision
meshes and self-collision on, a pose path of 200–320 waypoints (the hand's z axis down) at
0.1 m/s, boxes beside it, the natural boundary for an open path. Each case runs the pipeline a
user runs (``start_pose`` near the arm's home, then ``solve_feasible`` with the benchmark's
tolerances) and reports the wall time of each step, the NLP's pairs before and after screening,
iterations and Q*; then the benchmark's criteria are measured outside redres: pinocchio's
forward kinematics of the 500 Hz CSV the Solution writes (position error < 0.1 mm and rotation
error < 0.1° at every waypoint, the largest joint change between consecutive waypoints < 7°, the
URDF's joint limits) and coal's distances on the URDF's own collision meshes
(:func:`~redres.reports.meshes.check_meshes`: no contact with a box, none between links).
Quick runs the line past a box on the Panda only. Needs the ``robots`` extra.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ... import examples
from ...drivers.feasible import solve_feasible
from ...model.ik import start_pose
from ...model.problem import Problem
from ...model.tasks import PathTask, Task
from ...model.world import BoxObstacle
from ...model.world.screening import pair_rows
from ...results.verdict import Tolerances
from ..meshes import check_meshes
from .common import Report, load_average
from .workcell_levers import bench_levers

__all__ = ["CRITERIA", "bench_workcell", "case_problem", "fresh_case", "validate"]

#: The benchmark's success criteria: position [m], rotation [rad], joint step [rad].
CRITERIA = {"position": 1e-4, "rotation": math.radians(0.1), "joint_step": math.radians(7.0)}
#: The hand's z axis down.
DOWN = np.diag([1.0, -1.0, -1.0])
#: Home poses the start pose is found near (the Panda's ready pose; the xArm7's elbow up).
HOME = {"panda": examples.PANDA_READY, "xarm7": (0.0, -0.3, 0.0, 0.9, 0.0, 1.2, 0.0)}


def _line(K: int, turn: bool, x: float = 0.35, z: float = 0.35) -> Task:
    s = np.linspace(0.0, 1.0, K)
    points = np.column_stack([np.full(K, x), -0.45 + 0.9 * s, np.full(K, z)])
    angles = np.radians(60.0) * s if turn else np.zeros(K)
    rotations = np.array([DOWN @ _rz(a) for a in angles])
    return PathTask.from_waypoints(points, period=9.0, closed=False, orientations=rotations)


def _square(K: int, side: float = 0.4, corner: float = 0.05) -> Task:
    """A closed square (side [m]) with corners rounded to ``corner`` [m], as K waypoints equally
    spaced along it, 0.3 m above the floor in front of the arm."""
    h, r = side / 2, corner
    pieces = []
    for k in range(4):
        a = k * np.pi / 2
        center = (h - r) * np.sign([np.cos(a + np.pi / 4), np.sin(a + np.pi / 4)])
        before = (h - r) * np.sign([np.cos(a - np.pi / 4), np.sin(a - np.pi / 4)])
        out = r * np.array([np.cos(a), np.sin(a)])
        s = np.linspace(0.0, 1.0, 400, endpoint=False)[:, None]
        pieces.append(before + out + s * (center - before))  # the edge
        turn = a + np.linspace(0.0, np.pi / 2, 200, endpoint=False)
        pieces.append(center + r * np.column_stack([np.cos(turn), np.sin(turn)]))  # the corner
    dense = np.vstack(pieces)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0, append=dense[:1]), axis=1))])
    at = np.linspace(0.0, arc[-1], K, endpoint=False)
    loop = np.vstack([dense, dense[:1]])
    xy = np.column_stack([np.interp(at, arc, loop[:, i]) for i in range(2)])
    points = np.column_stack([0.45 + xy[:, 0], xy[:, 1], np.full(K, 0.30)])
    return PathTask.from_waypoints(points, period=20.0, closed=True, orientations=np.array([DOWN] * K))


def _rz(a: float) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a), 0.0], [np.sin(a), np.cos(a), 0.0], [0.0, 0.0, 1.0]])


def case_problem(arm, make_task, tf: float, boxes) -> Problem:
    """A case's Problem: ``arm`` on the task ``make_task()`` over [0, tf] among cubes given as
    (center, half side) [m]; the periodic boundary for a closed path, the natural one otherwise."""
    task = make_task()
    closed = (task.translation if hasattr(task, "translation") else task).closed
    cubes = tuple(BoxObstacle(center=c, half_extents=(h,) * 3, name=f"box{c[1]:+.2f}") for c, h in boxes)
    return Problem(arm, task, tf=tf, obstacles=cubes, boundary="periodic" if closed else "natural")


def fresh_case(name: str) -> tuple[Problem, np.ndarray]:
    """Case ``name`` of :data:`CASES` made anew (nothing built on it) and its start pose near the
    arm's home."""
    robot_name, make_task, tf, boxes = CASES[name]
    problem = case_problem(examples.robot(robot_name, collision="mesh"), make_task, tf, boxes)
    return problem, start_pose(problem, near=HOME[robot_name])


#: A 25 cm box beside the line, 12.5 cm from it.
BOX = ((0.6, 0.0, 0.125), 0.125)
#: name -> (robot, the task's maker, tf [s], boxes as (center, half side) [m])
CASES = {
    "panda line past a box (200 wp)": ("panda", lambda: _line(200, False), 9.0, [BOX]),
    "panda line, two boxes (200 wp)": (
        "panda",
        lambda: _line(200, False),
        9.0,
        [((0.55, -0.25, 0.075), 0.075), ((0.55, 0.25, 0.075), 0.075)],
    ),
    "panda line, turning 60 deg (200 wp)": ("panda", lambda: _line(200, True), 9.0, [BOX]),
    "panda closed square (320 wp)": ("panda", lambda: _square(320), 20.0, [((0.75, 0.0, 0.1), 0.1)]),
    "xarm7 line past a box (200 wp)": ("xarm7", lambda: _line(200, False), 9.0, [BOX]),
}


def validate(sol, folder: Path, rate: float = 500.0) -> dict:
    """The benchmark's criteria measured outside redres on ``sol``: pinocchio's kinematics of the
    CSV it writes at ``rate`` Hz (its waypoint instants by linear interpolation between rows),
    the URDF's joint limits, and coal's mesh distances (:func:`~redres.reports.meshes.check_meshes`).
    """
    import pinocchio as pin

    problem = sol.problem
    robot = problem.robot
    csv = sol.to_csv(folder / "motion.csv", rate=rate)
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    n = problem.n
    t, q = data[:, 0], data[:, 1 : 1 + n]
    model = pin.buildModelFromUrdf(str(robot.urdf_file))
    frame = model.getFrameId(robot.urdf.end_effector)
    joints = [j.name for j in robot.urdf.movable]
    pdata = model.createData()
    path = problem.task.translation if hasattr(problem.task, "translation") else problem.task
    _, instants = path.waypoint_instants(problem.t0, problem.tf)
    q_wp = np.array([[np.interp(ti, t, q[:, j]) for j in range(n)] for ti in instants])
    pos_err, rot_err = [], []
    for ti, qi in zip(instants, q_wp, strict=True):
        full = _pin_configuration(model, joints, qi)
        pin.framesForwardKinematics(model, pdata, full)
        M = pdata.oMf[frame]
        pos_err.append(float(np.linalg.norm(M.translation - np.asarray(path.position(ti)).ravel())))
        if hasattr(problem.task, "rotation"):
            Rd = np.array(problem.task.rotation_function(ti), float).reshape(3, 3)
            rot_err.append(float(np.linalg.norm(pin.log3(Rd.T @ M.rotation))))
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    idx = [model.joints[model.getJointId(name)].idx_q for name in joints]
    over = float(max(np.max(q - hi[idx]), np.max(lo[idx] - q), 0.0))
    step = float(np.max(np.abs(np.diff(q_wp, axis=0)))) if len(q_wp) > 1 else 0.0
    meshes = check_meshes(sol, rate=100.0)
    world = [p for p in meshes.pairs if p.kind == "obstacle"]
    own = meshes.self_pairs
    out = {
        "position_max": max(pos_err),
        "rotation_max": max(rot_err) if rot_err else 0.0,
        "joint_step_max": step,
        "joint_limit_excess": over,
        "mesh_world_min": min((p.distance for p in world), default=math.inf),
        "mesh_self_min": min((p.distance for p in own), default=math.inf),
    }
    out["valid"] = bool(
        out["position_max"] < CRITERIA["position"]
        and out["rotation_max"] < CRITERIA["rotation"]
        and out["joint_step_max"] < CRITERIA["joint_step"]
        and out["joint_limit_excess"] <= 0.0
        and out["mesh_world_min"] > 0.0
        and out["mesh_self_min"] > 0.0
    )
    return out


def _pin_configuration(model, joints: list[str], q: np.ndarray) -> np.ndarray:
    """pinocchio's configuration vector with the chain's joints at ``q`` (others neutral)."""
    import pinocchio as pin

    full = pin.neutral(model)
    for value, name in zip(q, joints, strict=True):
        full[model.joints[model.getJointId(name)].idx_q] = value
    return full


def run_case(name: str, robot_name: str, make_task, tf: float, boxes, folder: Path) -> dict:
    """One case through the user's pipeline, with the wall time of each step and the criteria."""
    wall: dict[str, float] = {}
    t = time.perf_counter()
    arm = examples.robot(robot_name, collision="mesh")
    wall["robot"] = time.perf_counter() - t
    t = time.perf_counter()
    problem = case_problem(arm, make_task, tf, boxes)
    task: Any = problem.task  # a PathTask or a PoseTask of one
    wall["problem"] = time.perf_counter() - t
    t = time.perf_counter()
    q0 = start_pose(problem, near=HOME[robot_name])
    wall["start_pose"] = time.perf_counter() - t
    tol = Tolerances(
        tracking=CRITERIA["position"], orientation=CRITERIA["rotation"], joint_step=CRITERIA["joint_step"]
    )
    t = time.perf_counter()
    sol = solve_feasible(problem, theta0=q0, tolerances=tol)
    wall["solve_feasible"] = time.perf_counter() - t
    t = time.perf_counter()
    checked = validate(sol, folder)
    wall["validate"] = time.perf_counter() - t
    screening = sol.extras.get("screening", {"pairs": len(pair_rows(problem)), "of": len(pair_rows(problem))})
    return {
        "N": problem.N,
        "waypoints": len(task.translation.waypoints if hasattr(task, "translation") else task.waypoints),
        "capsules": len(problem.capsules or ()),
        "pairs": screening["of"],
        "pairs_in_nlp": screening["pairs"],
        "iterations": sol.iterations,
        "cost": sol.cost,
        "feasible": sol.feasible,
        "verdict_failed": [c.name for c in sol.verdict.failed],
        "message": sol.message,
        "wall": wall,
        "total": sum(v for k, v in wall.items() if k != "validate"),
        "independent": checked,
        "iteration_s": sol.solve_time / max(sol.iterations, 1),
        "estimated_iteration_s": problem.resource_estimate()["iteration_time"],
        "load": load_average(),
    }


def bench_workcell(rep: Report) -> None:
    """Each case of :data:`CASES` (quick: the first), a row each."""
    try:
        examples.robot_urdf("panda")
        import coal  # noqa: F401
        import pinocchio  # noqa: F401
    except Exception as e:
        rep.row("workcell", f"skipped: needs the robots extra ({e})")
        return
    rep.data["workcell"] = {}
    cases = list(CASES.items())[:1] if rep.quick else list(CASES.items())
    for name, (robot_name, make_task, tf, boxes) in cases:
        with tempfile.TemporaryDirectory() as tmp:
            r = run_case(name, robot_name, make_task, tf, boxes, Path(tmp))
        rep.data["workcell"][name] = r
        ind = r["independent"]
        verdict = "feasible" if r["feasible"] else "infeasible " + ",".join(r["verdict_failed"])
        steps = ", ".join(f"{k} {v:.1f}" for k, v in r["wall"].items() if k != "validate")
        rep.row(
            f"workcell: {name}",
            f"{r['total']:.1f} s ({steps}); N = {r['N']}, pairs {r['pairs_in_nlp']}/{r['pairs']}, "
            f"{r['iterations']} its ({r['iteration_s']:.2f} s each, estimated "
            f"{r['estimated_iteration_s']:.2f}), Q* = {r['cost']:.5g}, verdict {verdict}; independent: "
            f"{'VALID' if ind['valid'] else 'NOT valid'} (pos {ind['position_max'] * 1e3:.3f} mm, "
            f"rot {math.degrees(ind['rotation_max']):.3f} deg, "
            f"step {math.degrees(ind['joint_step_max']):.2f} deg, "
            f"limits +{ind['joint_limit_excess']:.2g} rad, "
            f"meshes {ind['mesh_world_min'] * 1e3:.1f} / {ind['mesh_self_min'] * 1e3:.1f} mm)",
        )
    bench_levers(rep, fresh_case)
