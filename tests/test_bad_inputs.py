"""Bad inputs of issue 12 (items 5-8): each was a raw error, a silent wrong answer or noise before.

Every test feeds the input that failed and checks the clear redres error (or warning) it gives now.
"""

import dataclasses
import json
import os
import sys
import time
import warnings
import zipfile

import casadi as ca
import numpy as np
import pytest

import redres as rr
from redres._io import write_json
from redres.drivers.stage2 import search as search_module
from redres.drivers.stage2.checkpoint import Checkpoint
from redres.examples import paper_problem, planar_problem
from redres.model.problem import problem as problem_module
from redres.model.problem import resources


@pytest.fixture(scope="module")
def small():
    """The constrained paper example on a coarse grid (N = 20)."""
    return paper_problem(N=20)


@pytest.fixture(scope="module")
def small_sol(small):
    """A (short) direct solve of ``small``."""
    return rr.solve_direct(small, ipopt_options={"max_iter": 3})


@pytest.fixture(scope="module")
def saved(small_sol, tmp_path_factory):
    """``small_sol`` saved with its problem; the bytes of the file."""
    path = small_sol.save(tmp_path_factory.mktemp("saved") / "sol.npz")
    return path, path.read_bytes()


# -- 5. files that match their problem -------------------------------------------------------------


def test_a_saved_file_records_its_problems_fingerprint(saved, small):
    with np.load(saved[0]) as z:
        meta = json.loads(str(z["meta"]))
    assert meta["problem_fingerprint"] == small.fingerprint()


def test_load_with_a_problem_of_another_grid_names_what_differs(saved):
    with pytest.raises(rr.FileFormatError, match=r"another problem \(file vs given: N 20 vs 30\)"):
        rr.Solution.load(saved[0], paper_problem(N=30))


def test_load_with_another_weight_of_the_same_shape_is_refused(saved):
    # before: loaded silently (the shapes fit), violations and costs then belonged to another problem
    with pytest.raises(rr.FileFormatError, match=r"pose_weight 1\.0 vs 2\.0"):
        rr.Solution.load(saved[0], paper_problem(N=20, pose_weight=2.0))


def test_load_with_another_robot_names_the_robot(saved):
    other = rr.PlanarArm([3.0, 2.5, 2.1])
    with pytest.raises(rr.FileFormatError, match=r"robot_hash '[0-9a-f]{16}' vs '[0-9a-f]{16}'"):
        rr.Solution.load(saved[0], paper_problem(N=20, robot=other, theta0=None))


def test_load_with_the_same_problem_and_another_start_pose_works(saved, small_sol):
    other_start = small_sol.theta[0] + np.array([0.0, 0.0, 1e-3])  # theta0 is not part of a problem
    back = rr.Solution.load(saved[0], paper_problem(N=20, theta0=other_start))
    np.testing.assert_array_equal(back.theta, small_sol.theta)


def test_a_file_saved_without_a_problem_loads_only_where_its_shapes_fit(small_sol, small, tmp_path):
    path = dataclasses.replace(small_sol, problem=None).save(tmp_path / "bare.npz")
    assert rr.Solution.load(path, small).problem is small
    with pytest.raises(rr.FileFormatError, match=r"theta has shape \(21, 3\), the problem needs \(31, 3\)"):
        rr.Solution.load(path, paper_problem(N=30))
    with pytest.raises(rr.FileFormatError, match="grid"):
        rr.Solution.load(path, paper_problem(N=20, tf=2.0, boundary="natural"))


def _truncated(b):
    return b[: len(b) // 2]


def _garbage(b):
    return b"this is not a zip file at all"


def _zero_bytes(b):
    return b""


def _rewrite(b, tmp_path, change):
    src = tmp_path / "src.npz"
    src.write_bytes(b)
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    change(arrays)
    out = tmp_path / "changed.npz"
    np.savez(out, **arrays)
    return out.read_bytes()


CORRUPTIONS = {
    "truncated": (_truncated, "truncated or not an .npz"),
    "not a zip": (_garbage, "truncated or not an .npz"),
    "empty": (_zero_bytes, "truncated or not an .npz"),
    "meta not JSON": (lambda a: a.__setitem__("meta", np.array("{not json")), "metadata is not JSON"),
    "meta a list": (lambda a: a.__setitem__("meta", np.array("[1, 2]")), "kind None"),
    "no theta": (lambda a: a.pop("theta"), r"no array\(s\) theta"),
    "no meta": (lambda a: a.pop("meta"), "no metadata"),
    "meta without cost": (
        lambda a: a.__setitem__(
            "meta", np.array(json.dumps({k: v for k, v in json.loads(str(a["meta"])).items() if k != "cost"}))
        ),
        "no cost in its metadata",
    ),
}


@pytest.mark.parametrize("corruption", list(CORRUPTIONS))
def test_a_truncated_or_malformed_file_is_a_file_format_error(saved, tmp_path, corruption):
    # before: zipfile.BadZipFile, EOFError, KeyError or AttributeError
    change, message = CORRUPTIONS[corruption]
    data = saved[1]
    if corruption in ("truncated", "not a zip", "empty"):
        data = change(data)
    else:
        data = _rewrite(data, tmp_path, change)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(data)
    with pytest.raises(rr.FileFormatError, match=message):
        rr.Solution.load(bad)


def test_a_truncated_member_is_a_file_format_error(saved, tmp_path):
    # a zip whose directory is intact but whose theta member is cut: before, a raw zlib/zipfile error
    bad = tmp_path / "cut.npz"
    with zipfile.ZipFile(saved[0]) as src, zipfile.ZipFile(bad, "w", zipfile.ZIP_STORED) as dst:
        for info in src.infolist():
            raw = src.read(info)
            dst.writestr(info.filename, raw[:20] if info.filename == "theta.npy" else raw)
    with pytest.raises(rr.FileFormatError, match=r"truncated or not an \.npz"):
        rr.Solution.load(bad)


def _checkpoint_with(tmp_path, lines: list[str], raw: bytes | None = None):
    path = tmp_path / "search.jsonl"
    if raw is not None:
        path.write_bytes(raw)
    else:
        path.write_text("\n".join(lines) + "\n")
    return path


HEADER = json.dumps({"kind": "redres.checkpoint", "version": 2, "fingerprint": "fp"})
EVALUATION = {
    "alpha": [0.1],
    "branch": 1,
    "theta0": [0.0, 1.0, 2.0],
    "cost": 2.5,
    "success": True,
    "status": "converged",
    "feasible": True,
}


def test_a_checkpoint_line_whose_cost_is_not_a_number_is_a_file_format_error(tmp_path):
    path = _checkpoint_with(tmp_path, [HEADER, json.dumps(EVALUATION | {"cost": "2.5"})])
    with pytest.raises(rr.FileFormatError, match=r"line 2 is not a stage-2 evaluation: field 'cost'"):
        Checkpoint(path, "fp")
    assert Checkpoint(_checkpoint_with(tmp_path, [HEADER, json.dumps(EVALUATION)]), "fp").done


def test_a_binary_checkpoint_is_a_file_format_error(tmp_path):
    path = _checkpoint_with(tmp_path, [], raw=bytes(range(128, 256)) * 4)
    with pytest.raises(rr.FileFormatError, match="not a text file"):
        Checkpoint(path, "fp")


@pytest.mark.parametrize("header", ["[1, 2, 3]", '"redres.checkpoint"', "42", "{}"])
def test_a_checkpoint_header_that_is_not_the_expected_object_is_a_file_format_error(tmp_path, header):
    with pytest.raises(rr.FileFormatError, match="its first line is not the header"):
        Checkpoint(_checkpoint_with(tmp_path, [header]), "fp")


# -- checkpoint lines that no search wrote ----------------------------------------------------------

SEARCH = dict(method="grid", grid_points=4, progress=False, refine=False, compiled=False)


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    """A small search's problem, the lines of its checkpoint, and its result."""
    problem = paper_problem(constraints=False, N=20)
    path = tmp_path_factory.mktemp("search") / "clean.jsonl"
    result = rr.search_initial_pose(problem, checkpoint=path, **SEARCH)
    return problem, path.read_text().splitlines(), result


def _edited(searched, tmp_path, change, which="worst") -> tuple:
    """The checkpoint with one solved line changed (the costliest, or every one); returns the path and
    the number of the line changed."""
    _, lines, _ = searched
    records = [json.loads(line) for line in lines[1:]]
    solved = [i for i, r in enumerate(records) if r["v"] is not None]
    picks = solved if which == "all" else [max(solved, key=lambda i: records[i]["cost"])]
    for i in picks:
        change(records[i])
    path = tmp_path / "edited.jsonl"
    path.write_text("\n".join([lines[0], *map(json.dumps, records)]) + "\n")
    return path, picks[0] + 2


@pytest.mark.parametrize(
    ("change", "message"),
    [
        # before: the line became the best, and best_cost_grid reported -1
        ({"cost": -1.0}, r"field 'cost' is -1\.0, below 0: every term of this problem's Q\* is >= 0"),
        # before: never re-solved, silently left out
        ({"cost": -np.inf}, r"field 'cost' has the wrong type or value: -inf"),
        # before: a raw "cannot reshape array of size 1 into shape (21,1)"
        ({"v": None}, r"field 'v' is null, but a solved evaluation \(finite cost\) keeps its node controls"),
        (
            {"v": [[0.0]]},
            r"field 'v' has 1 row\(s\) of 1 entries; the problem's node controls have shape \(21, 1\)",
        ),
        # before: a raw CasADi "Input 0 (theta) has mismatching shape"
        ({"theta0": [0.1, 0.2]}, r"field 'theta0' has 2 entries, the problem has n = 3 joints"),
    ],
)
def test_a_checkpoint_line_no_search_wrote_is_refused_naming_the_field(searched, tmp_path, change, message):
    path, line = _edited(searched, tmp_path, lambda r: r.update(change))
    with pytest.raises(rr.FileFormatError, match=f"line {line} is not a stage-2 evaluation: {message}"):
        rr.search_initial_pose(searched[0], checkpoint=path, **SEARCH)


def test_a_checkpoint_pose_off_the_task_start_is_named_as_such(searched, tmp_path):
    path, line = _edited(searched, tmp_path, lambda r: r.update(theta0=[t + 0.3 for t in r["theta0"]]))
    with pytest.raises(
        rr.FileFormatError,
        match=rf"line {line} .* field 'theta0' puts the end effector 0\.8 from the task's start",
    ) as e:
        rr.search_initial_pose(searched[0], checkpoint=path, **SEARCH)
    assert "singular" not in str(e.value)


def test_the_reused_winner_of_a_search_is_integrated_again(searched, tmp_path):
    # before: a line edited to cost 0.001 (its motion costs 3.88) was returned as the best, unchecked
    path, line = _edited(searched, tmp_path, lambda r: r.update(cost=0.001))
    with pytest.raises(
        rr.FileFormatError, match=rf"line {line} records Q\* = 0\.001 .* its controls give 3\.88"
    ):
        rr.search_initial_pose(searched[0], checkpoint=path, **SEARCH)
    again = rr.search_initial_pose(
        searched[0], checkpoint=_edited(searched, tmp_path, lambda r: r)[0], **SEARCH
    )
    assert again.n_reused > 0 and again.n_computed == 0  # an unedited checkpoint is all reused
    assert again.best.cost == searched[2].best.cost


def test_a_negative_cost_is_possible_with_a_pose_cost_that_can_be_negative(searched, tmp_path):
    problem = searched[0]
    signed = problem.replace(pose_cost=lambda robot, th: ca.sin(th[0]))
    assert problem.cost_floor == 0.0 and signed.cost_floor == -np.inf
    path, _ = _edited(searched, tmp_path, lambda r: r.update(cost=-1.0))
    assert Checkpoint(path, json.loads(searched[1][0])["fingerprint"], signed).done
    with pytest.raises(rr.FileFormatError, match="below 0"):
        Checkpoint(path, json.loads(searched[1][0])["fingerprint"], problem)


def test_saved_files_get_the_users_normal_permissions(small_sol, tmp_path):
    old = os.umask(0o022)
    try:
        sol = small_sol.save(tmp_path / "sol.npz")
        summary = write_json(tmp_path / "summary.json", {"a": 1})
    finally:
        os.umask(old)
    assert oct(sol.stat().st_mode & 0o777) == oct(0o644)  # before: 0o600 from the temporary file
    assert oct(summary.stat().st_mode & 0o777) == oct(0o644)


# -- 6. resources refused up front ---------------------------------------------------------------


def test_a_huge_N_is_refused_in_milliseconds_with_an_estimate():
    start = time.perf_counter()
    with pytest.raises(
        rr.InvalidProblemError, match=r"N = 10000000 is too large.*GB of memory.*use N <= \d+"
    ):
        paper_problem(N=10**7)  # before: 28 s, then std::bad_alloc
    assert time.perf_counter() - start < 1.0


def test_the_largest_accepted_N_is_the_one_the_message_gives(small):
    with pytest.raises(rr.InvalidProblemError, match=r"use N <= (\d+)") as info:
        paper_problem(N=10**6)
    n_max = int(info.value.args[0].split("use N <= ")[1].split(",")[0])
    at, above = small.resource_estimate(n_max), small.resource_estimate(n_max + 1)
    assert at["memory"] <= resources.MEMORY_LIMIT and at["solve_time"] <= resources.TIME_LIMIT
    assert above["memory"] > resources.MEMORY_LIMIT or above["solve_time"] > resources.TIME_LIMIT
    # linear in N, with the measured 28 KB per interval for the paper's n = 3
    assert at["memory"] - small.resource_estimate(n_max - 1000)["memory"] == pytest.approx(1000 * 28e3)


def test_a_grid_of_ten_thousand_per_dimension_is_refused_before_any_work(tmp_path):
    p = planar_problem(4, N=10)  # n - m = 2
    path = tmp_path / "grid.jsonl"
    start = time.perf_counter()
    with pytest.raises(rr.InvalidOptionError, match=r"10000\^2 = 100,000,000 stage-1 solves \(about .* h"):
        rr.search_initial_pose(p, "grid", grid_points=10**4, checkpoint=path, progress=False)
    assert time.perf_counter() - start < 1.0 and not path.exists()  # before: ran out of memory


def test_the_refused_grid_names_the_largest_budget_that_fits():
    p = planar_problem(4, N=10)
    with pytest.raises(rr.InvalidOptionError, match=r"use grid_points <= 316 for n − m = 2"):
        rr.search_initial_pose(p, "grid", grid_points=317, progress=False)
    with pytest.raises(rr.InvalidOptionError, match=r"ep search with evaluations=1000000"):
        rr.search_initial_pose(p, "ep", evaluations=10**6, progress=False)


@pytest.mark.parametrize("batch_size", [0, -1, 1.5, True, "8"])
def test_a_bad_batch_size_is_an_invalid_option(small, batch_size):
    with pytest.raises(rr.InvalidOptionError, match="batch_size must be an integer >= 1"):
        rr.search_initial_pose(small, "grid", grid_points=2, batch_size=batch_size, progress=False)


# -- 7. every error a RedresError ----------------------------------------------------------------


def test_a_task_that_is_nan_everywhere_names_the_task(small):
    nan_task = rr.Task(lambda t: ca.vertcat(np.nan * t, np.nan), name="broken")
    with pytest.raises(rr.InvalidProblemError, match=r"the task Task\(name='broken'.*not finite.*t = 0 s"):
        rr.Problem(small.robot, nan_task, theta0=small.theta0, boundary="natural")  # before: LinAlgError


def test_obstacles_none_or_a_single_obstacle_are_accepted(small):
    ob = small.obstacles[0]
    kw = dict(robot=small.robot, task=small.task, theta0=small.theta0, N=20)
    assert rr.Problem(**kw, obstacles=None).obstacles == ()  # before: TypeError
    assert rr.Problem(**kw, obstacles=ob).obstacles == (ob,)  # before: TypeError
    with pytest.raises(rr.InvalidProblemError, match="obstacles must be an Obstacle, a sequence"):
        rr.Problem(**kw, obstacles=3)


def test_compare_with_a_zero_cost_gives_inf_not_zero_division(small_sol):
    zero = dataclasses.replace(small_sol, cost=0.0)
    c = rr.compare(small_sol, zero)  # before: ZeroDivisionError
    assert c.relative_cost_difference == np.inf and c.cost_difference == small_sol.cost
    assert rr.compare(zero, zero).relative_cost_difference == 0.0
    assert "inf%" in c.table()


def test_an_unknown_ipopt_option_is_named(small):
    with pytest.raises(rr.InvalidOptionError, match="unknown IPOPT option 'max_itr'") as info:
        rr.solve_direct(small, ipopt_options={"max_itr": 5})  # before: raw CasADi RuntimeError
    assert isinstance(info.value.__cause__, RuntimeError)


def test_a_mistyped_ipopt_option_is_named(small):
    with pytest.raises(rr.InvalidOptionError, match=r"ipopt_options\['max_iter'\] = '5': type mismatch"):
        rr.solve_direct(small, ipopt_options={"max_iter": "5"})
    with pytest.raises(rr.InvalidOptionError, match="ipopt_options must be a dict"):
        rr.solve_direct(small, ipopt_options=5)


@pytest.mark.parametrize(
    ("base", "message"),
    [
        (np.eye(3), r"4x4 homogeneous transform, got shape \(3, 3\)"),  # before: CasADi slice assertion
        (np.full((4, 4), np.nan), "base must be finite"),  # before: accepted
        (2 * np.eye(4), "rigid transform"),  # before: accepted, a scaled chain
    ],
)
def test_a_bad_dh_base_is_refused(base, message):
    with pytest.raises(rr.InvalidProblemError, match=message):
        rr.SerialChain.from_dh([0.3, 0.3, 0.2], [0, 0, 0], [0, 0, 0], base=base)


@pytest.mark.parametrize("field", ["a", "d", "alpha", "offset", "tool_d"])
def test_nan_in_a_dh_parameter_is_refused(field):
    kw = dict(a=[0.3, 0.3, 0.2], d=[0.0, 0.0, 0.0], alpha=[0.0, 0.0, 0.0], offset=[0.0, 0.0, 0.0])
    kw[field] = np.nan if field == "tool_d" else [0.0, np.nan, 0.0]
    with pytest.raises(rr.InvalidProblemError, match=f"{field} must be finite"):
        rr.SerialChain.from_dh(**kw)


def test_a_pose_cost_that_raises_is_an_invalid_problem_with_its_cause(small):
    with pytest.raises(
        rr.InvalidProblemError, match=r"pose_cost.*ZeroDivisionError: division by zero"
    ) as info:
        small.replace(pose_cost=lambda robot, th: 1 / 0)  # before: the raw ZeroDivisionError
    assert isinstance(info.value.__cause__, ZeroDivisionError)


def test_a_pose_cost_that_returns_an_mx_is_an_invalid_problem(small):
    # θ is an SX symbol: an MX is no expression of it (the raw error was casadi's NotImplementedError)
    with pytest.raises(rr.InvalidProblemError, match=r"pose_cost\(robot, theta\) must return a scalar"):
        small.replace(pose_cost=lambda robot, th: ca.MX(1.0))


def test_a_task_returning_a_string_is_an_invalid_problem():
    with pytest.raises(rr.InvalidProblemError, match="must return a CasADi expression or numbers, got 'abc'"):
        rr.Task(lambda t: "abc")  # before: CasADi NotImplementedError


@pytest.mark.parametrize("rotation", [np.full((3, 3), np.nan), lambda t: ca.DM.eye(3) * np.nan])
def test_a_pose_task_rotation_with_nan_is_refused(rotation):
    with pytest.raises(rr.InvalidProblemError, match=r"rotation.* must be finite"):
        rr.PoseTask(rr.Circle((0.5, 0.0, 0.5), 0.1), rotation)  # before: accepted (NaN fails no test)


@pytest.mark.parametrize("alpha", [[np.nan], [np.inf], ["x"]])
def test_a_manifold_alpha_that_is_not_finite_is_an_invalid_option(small, alpha):
    with pytest.raises(rr.InvalidOptionError, match="alpha must be"):
        rr.SelfMotionManifold(small).theta(alpha)  # before: a NaN pose, with RuntimeWarnings


def test_a_task_velocity_that_is_nan_between_the_nodes_is_reported_as_the_tasks(small):
    # finite at the grid times, NaN at the RK4 midpoints t_k + h/2
    base = small.task.position_function
    task = rr.Task(
        lambda t: base(t) + ca.if_else(ca.fabs(ca.sin(10 * np.pi * t)) > 0.99, np.nan * t, 0),
        period=1.0,
    )
    p = small.replace(task=task, N=10)
    with pytest.raises(rr.InvalidProblemError, match=r"the task's velocity is not finite at t = 0\.05 s"):
        rr.solve_direct(p)  # before: SingularityError("... drives the arm through a singularity")


def test_a_pose_cost_that_is_nan_at_a_finite_pose_is_reported_as_the_pose_costs(small):
    p = small.replace(pose_cost=lambda robot, th: ca.log(th[0] - 10.0))  # NaN for theta_1 < 10
    with pytest.raises(rr.InvalidProblemError, match=r"the pose cost p\(θ\) is not finite at t = 0 s"):
        rr.solve_direct(p)  # before: SingularityError


def test_a_non_finite_initial_guess_is_an_invalid_option(small, small_sol):
    with pytest.raises(rr.InvalidOptionError, match="non-finite controls"):
        rr.solve_direct(small, initial_guess=np.full_like(small_sol.v, np.nan))


def test_a_start_pose_the_projection_moves_far_is_refused(small):
    far = np.array(small.theta0) + np.array([18.0, 0.0, 0.0])
    loose = small.replace(pose_tolerance=100.0)
    with pytest.raises(
        rr.PoseError, match=r"moved it by 0\.7\d* rad \(limit MAX_POSE_SHIFT = 0\.5 rad\)"
    ) as e:
        loose.start_pose(far)  # before: silently replaced by a pose 0.72 rad away
    assert e.value.distance > problem_module.MAX_POSE_SHIFT == e.value.tolerance
    with pytest.raises(rr.PoseError, match="MAX_POSE_SHIFT"):
        small.replace(pose_tolerance=100.0, theta0=far)


def test_a_start_pose_outside_the_joint_limits_warns(small):
    outside = rr.SelfMotionManifold(small).theta([-3.0], 1)  # on the task's start, theta_3 = 2.36 > 2.1
    with pytest.warns(rr.JointLimitWarning, match=r"joint3 at 2\.36\d* rad, limits \[-2\.1, 2\.1\]"):
        small.start_pose(outside)
    with pytest.warns(rr.JointLimitWarning):
        small.replace(theta0=outside)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        small.start_pose(small.theta0)  # inside: quiet


# -- 8. quiet by default --------------------------------------------------------------------------


def test_no_progress_bar_by_default_where_stderr_is_not_a_terminal(monkeypatch):
    pytest.importorskip("tqdm")

    class Pipe:
        def __init__(self, tty):
            self.tty = tty

        def isatty(self):
            return self.tty

        def write(self, s):
            return len(s)

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stderr", Pipe(False))
    assert search_module._progress_bar(10, None, "x") is None  # before: a bar (default progress=True)
    assert search_module._progress_bar(10, "auto", "x") is None
    bar = search_module._progress_bar(10, True, "x")  # asked for: shown anyway
    assert bar is not None
    bar.close()
    monkeypatch.setattr(sys, "stderr", Pipe(True))
    bar = search_module._progress_bar(10, None, "x")
    assert bar is not None
    bar.close()


def test_a_bad_progress_value_is_an_invalid_option(small):
    with pytest.raises(rr.InvalidOptionError, match="progress must be True, False, None or 'auto'"):
        rr.search_initial_pose(small, "grid", grid_points=2, progress="yes")


# -- options refused before any work, messages that say what is wrong ---------------------------------


def test_unknown_options_of_solve_feasible_and_the_examples_are_refused_before_any_work():
    fresh = paper_problem(N=20)
    with pytest.raises(rr.InvalidOptionError, match="solve_feasible: the direct solver has no option"):
        rr.solve_feasible(fresh, foo=1)
    assert "model" not in fresh.__dict__  # nothing was built
    with pytest.raises(rr.InvalidProblemError, match=r"Problem has no field\(s\) \['foo'\]"):
        paper_problem(foo=1)  # before: a raw TypeError from Problem.__init__
    with pytest.raises(rr.InvalidProblemError, match=r"Problem has no field\(s\) \['foo'\]"):
        rr.examples.panda_pose_problem(foo=1)


def test_rate_weights_without_velocity_limits_say_so(small):
    # before: "velocity_penalty_weights (K_t) must have length 0, got 6"
    with pytest.raises(
        rr.InvalidProblemError, match=r"has 6 entries, but the problem has no velocity limits"
    ):
        small.replace(velocity_limits=None)
    assert (
        small.replace(velocity_limits=None, velocity_penalty_weights=100.0).velocity_penalty_weights.size == 0
    )


def test_comparing_solutions_of_different_problems_warns_what_differs(small, small_sol):
    other = rr.solve_direct(small.replace(pose_weight=2.0), ipopt_options={"max_iter": 3})
    with pytest.warns(UserWarning, match=r"solve different problems \(pose_weight 1\.0 vs 2\.0"):
        c = rr.compare(small_sol, other)  # before: a cost difference without a word
    assert np.isfinite(c.cost_difference)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        rr.compare(small_sol, rr.solve_direct(small, ipopt_options={"max_iter": 2}))  # one problem: quiet


def test_tasks_and_robots_cannot_change_under_a_problem(small):
    # before: problem.task.radius = 5 was accepted and silently ignored by the problem's model
    with pytest.raises(rr.ImmutableError, match=r"a Circle cannot be changed once made \(Circle\.radius\)"):
        small.task.radius = 5
    assert small.task.radius == 1.0 and isinstance(rr.ImmutableError("x"), AttributeError)
    path = rr.PathTask.from_waypoints(
        [[3.0, 1.0], [4.0, 0.0], [3.0, -1.0], [2.0, 0.0]], period=1.0, closed=True
    )
    pose = rr.PoseTask(rr.Circle((0.4, 0.0, 0.5), 0.1, normal=(0, 0, 1)), np.eye(3))
    for obj, name in [(small.robot, "link_lengths"), (small.robot, "name"), (path, "period"), (pose, "name")]:
        with pytest.raises(rr.ImmutableError):
            setattr(obj, name, 1)
        with pytest.raises(rr.ImmutableError):
            delattr(obj, name)
    chain = rr.examples.panda()
    with pytest.raises(rr.ImmutableError):
        chain.dh = {}


def test_solve_feasible_refuses_a_fixed_start_inside_an_obstacle_before_any_solve():
    # the pose at t0 is fixed: no round and no hard solve can take the elbow out of the ball
    # (a TIAGo start inside a box took 279 s of solves to end infeasible)
    arm = rr.PlanarArm([1.0, 1.0, 1.0])
    theta0 = np.array([-1.3041, 1.3701, 1.0507])
    ball = rr.BallObstacle(arm.point("joint2", theta0), 0.2, point="joint2", name="post")
    pb = rr.Problem(arm, rr.Circle((1.5, 0.0), 0.2), theta0=theta0, obstacles=(ball,), N=20)
    with pytest.raises(rr.PoseError, match=r"theta0 puts the robot 0\.2 into post at t0 = 0 s") as info:
        rr.solve_feasible(pb)
    assert info.value.distance == pytest.approx(0.2, abs=1e-4) and "free_initial_pose=True" in str(info.value)
    far = rr.BallObstacle(arm.point("joint2", theta0) + 3.0, 0.2, point="joint2", name="post")
    assert rr.solve_feasible(pb.replace(obstacles=(far,))).feasible  # a start clear of it: solved
