"""Threads and Ctrl-C (issue 12, items 3 and 4).

Threads: solves that share one problem (and so one model and one IPOPT solver) run at once and
give exactly the serial results. Before the fix they got each other's results and corrupted the
heap (``free(): invalid pointer``), so the threaded parts run in a child process: a regression
fails the test instead of killing pytest.

Ctrl-C: a SIGINT that reaches IPOPT inside a serial search stops the search (``complete=False``)
without recording the interrupted solve; a resume from the checkpoint then computes exactly the
evaluations that had not finished, with the results of a clean run.
"""

import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import redres as rr
from redres._interrupts import is_interrupt


def _run_child(code: str, timeout: float = 300) -> dict:
    """Run ``code`` in a fresh interpreter on this redres; it prints one JSON object last."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(Path(rr.__file__).parents[1]), env.get("PYTHONPATH", "")])
    proc = subprocess.run(
        [sys.executable, "-W", "ignore", "-c", code], capture_output=True, text=True, timeout=timeout, env=env
    )
    assert proc.returncode == 0, f"child exited with {proc.returncode}:\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


FOUR_THREADS = r"""
import json, threading
import numpy as np
import redres as rr

pb = rr.examples.paper_problem()            # one problem: one model, one NLP for every thread
man = rr.SelfMotionManifold(pb)
alpha0, branch = man.coordinates(pb.theta0)
poses = [man.theta(alpha0 + d, branch) for d in (-0.06, -0.03, 0.03, 0.06)]
previous = rr.solve_direct(pb)              # the warm start: a previous solution

def solve(pose):
    s = rr.solve_direct(pb, theta0=pose, initial_guess=previous)
    return [s.cost, s.status, s.solver_status, s.iterations]

serial = [solve(p) for p in poses]
start = threading.Barrier(len(poses))
threaded = [None] * len(poses)
def work(k):
    start.wait()                            # all four solve at the same moment
    try:
        threaded[k] = solve(poses[k])
    except Exception as e:                  # e.g. a spurious SingularityError
        threaded[k] = repr(e)
threads = [threading.Thread(target=work, args=(k,)) for k in range(len(poses))]
for t in threads:
    t.start()
for t in threads:
    t.join()
print(json.dumps({"serial": serial, "threaded": threaded}))
"""


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
def test_four_threads_on_one_problem_give_the_serial_results():
    out = _run_child(FOUR_THREADS)
    serial, threaded = out["serial"], out["threaded"]
    assert all(isinstance(t, list) for t in threaded), threaded
    for (s_cost, *s_info), (t_cost, *t_info) in zip(serial, threaded, strict=True):
        assert t_cost == pytest.approx(s_cost, abs=1e-12, rel=0)
        assert t_info == s_info  # status, IPOPT's status and iteration count
    assert {s[1] for s in serial} == {"converged"} and min(s[3] for s in serial) > 0
    print("four threads, warm-started:", [[round(s[0], 9), s[3]] for s in serial])


THREAD_POOL_SEARCH = r"""
import json
from concurrent.futures import ThreadPoolExecutor
import redres as rr

pb = rr.examples.paper_problem(False)
kw = dict(method="grid", grid_points=8, progress=False, refine=False)
serial = rr.search_initial_pose(pb, **kw)
with ThreadPoolExecutor(2) as ex:
    pool = rr.search_initial_pose(pb, executor=ex, **kw)
row = lambda r: [[e.branch, list(e.alpha), e.cost, e.status] for e in r.evaluations]
out = {"serial": row(serial), "pool": row(pool), "theta0": [list(r.theta0) for r in (serial, pool)]}
print(json.dumps(out))
"""


@pytest.mark.slow
def test_thread_pool_stage2_gives_the_serial_result():
    out = _run_child(THREAD_POOL_SEARCH)
    serial, pool = out["serial"], out["pool"]
    assert [e[:2] for e in pool] == [e[:2] for e in serial]
    assert [e[3] for e in pool] == [e[3] for e in serial]
    finite = [i for i, e in enumerate(serial) if np.isfinite(e[2])]
    assert len(finite) >= 8
    np.testing.assert_allclose([pool[i][2] for i in finite], [serial[i][2] for i in finite], rtol=1e-9)
    np.testing.assert_allclose(out["theta0"][1], out["theta0"][0], atol=1e-12)


# -- Ctrl-C -----------------------------------------------------------------------------------


@pytest.fixture(autouse=True)
def ctrl_c_raises():
    """SIGINT raises KeyboardInterrupt during each test, whatever disposition the process inherited
    (a background job ignores SIGINT); the inherited one is restored afterwards."""
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, inherited)


@contextlib.contextmanager
def sigints(delays):
    """Send SIGINT to this process after each delay [s]; a signal that comes too late fails the
    test instead of aborting pytest."""
    timers = [threading.Timer(d, os.kill, (os.getpid(), signal.SIGINT)) for d in delays]
    for t in timers:
        t.start()
    try:
        yield
    except KeyboardInterrupt:
        pytest.fail("a KeyboardInterrupt escaped the code under test")
    finally:
        late = []
        previous = signal.signal(signal.SIGINT, lambda *_: late.append(1))
        try:
            for t in timers:
                t.cancel()
                t.join()
        finally:
            signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def ctrl_c_again_on_warning(times: int):
    """Record warnings; on the one that says the search (or its refinement) was interrupted, press
    Ctrl-C ``times`` more: the search warns as it wraps up."""
    shown = []

    def showwarning(message, *args, **kwargs):
        shown.append(str(message))
        if "interrupted" in str(message):
            for _ in range(times):
                os.kill(os.getpid(), signal.SIGINT)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = showwarning
        yield shown


def _records(path):
    return [json.loads(line) for line in Path(path).read_text().splitlines()[1:]]


SEARCH = dict(method="grid", grid_points=4, batch_size=4, progress=False, refine=False)


def _clean(problem, path, **kw):
    res = rr.search_initial_pose(problem, checkpoint=path, **(SEARCH | kw))
    assert res.complete and res.n_computed == 6
    return res, path


@pytest.fixture(scope="module")
def clean_search(paper_free, tmp_path_factory):
    """The search the interrupted ones must reproduce (two batches; the second warm-started)."""
    return _clean(paper_free, tmp_path_factory.mktemp("clean") / "stage2.jsonl")


def _interrupted_search(problem, path, fraction, again, capfd, **kw):
    """SEARCH with a checkpoint, Ctrl-C inside the second solve (+ ``again`` more while it wraps up).

    The signal comes ``fraction`` of the first solve's time after the first evaluation finished,
    while the second solve (about as long: both are cold) is inside IPOPT, whatever the speed
    of the machine.
    """
    stack, started = contextlib.ExitStack(), []

    def after_first(e):
        if not started:
            started.append(e)
            stack.enter_context(sigints([fraction * e.solve_time]))

    t0 = time.perf_counter()
    try:
        with ctrl_c_again_on_warning(again) as shown, stack:
            part = rr.search_initial_pose(problem, checkpoint=path, callback=after_first, **(SEARCH | kw))
    except KeyboardInterrupt:
        pytest.fail("a KeyboardInterrupt escaped the search")
    elapsed = time.perf_counter() - t0
    assert any("search interrupted" in m for m in shown)
    # inside the second solve (IPOPT saw it, the watch it calls did, or the Python around it: the
    # load decides); that it stopped that solve, the checkpoint says (_check_resume)
    capfd.readouterr()
    return part, elapsed


def _check_resume(problem, path, part, clean, **kw):
    assert not part.complete
    recorded = _records(path)
    assert len(recorded) == part.n_computed == 1  # the finished solve only, not the interrupted one
    assert recorded[0]["status"] in ("converged", "acceptable")
    full = rr.search_initial_pose(problem, checkpoint=path, **(SEARCH | kw))
    assert full.complete and full.n_reused == 1 and full.n_computed == clean.n_computed - 1
    after = _records(path)
    keys = [(r["branch"], r["alpha"][0]) for r in after]
    assert len(keys) == len(set(keys)) == clean.n_computed  # nothing computed twice
    clean_cost = {(e.branch, e.alpha[0]): e.cost for e in clean.evaluations}
    for r in after:
        assert r["status"] not in ("interrupted", "failed")
        assert r["cost"] == pytest.approx(clean_cost[(r["branch"], r["alpha"][0])], rel=1e-9)
    assert [e.cost for e in full.evaluations] == pytest.approx([e.cost for e in clean.evaluations], rel=1e-9)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handler restored


@pytest.mark.slow  # over 1.5 s on a quiet 2-core machine
def test_ctrl_c_inside_ipopt_stops_the_search_and_a_resume_finishes_it(
    paper_free, clean_search, tmp_path, capfd
):
    path = tmp_path / "stage2.jsonl"
    part, elapsed = _interrupted_search(paper_free, path, 0.3, 0, capfd)
    first = next(e for e in part.evaluations if e.status == "converged")
    assert elapsed < 2.5 * first.solve_time + 1.0  # promptly: stopped in the second solve, no refinement
    _check_resume(paper_free, path, part, clean_search[0])


def test_repeated_ctrl_c_still_returns_the_interrupted_search(paper_free, clean_search, tmp_path, capfd):
    path = tmp_path / "stage2.jsonl"
    part, _ = _interrupted_search(paper_free, path, 0.3, 2, capfd)  # three Ctrl-C in all
    _check_resume(paper_free, path, part, clean_search[0])


def test_ctrl_c_during_refinement_returns_the_unrefined_best(paper_free, clean_search, tmp_path):
    path = tmp_path / "stage2.jsonl"
    shutil.copy(clean_search[1], path)  # every evaluation on file: the refinement is all that runs
    kw = SEARCH | {"refine": True, "finish": False}  # the refinement alone: the Ctrl-C lands in it
    refined = rr.search_initial_pose(paper_free, checkpoint=path, **kw)  # builds the refinement's NLP
    assert refined.complete and refined.n_computed == 0
    from redres.solvers.direct import solve as direct_solve

    real, calls = direct_solve.call_nlpsol, []

    def interrupted(*args, **kwargs):  # the Ctrl-C inside the refinement's first solve, whatever the load
        calls.append(1)
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGINT)
        return real(*args, **kwargs)

    with ctrl_c_again_on_warning(1) as shown, pytest.MonkeyPatch.context() as mp:
        mp.setattr(direct_solve, "call_nlpsol", interrupted)
        with sigints([]):  # fails the test if a KeyboardInterrupt escapes the search
            res = rr.search_initial_pose(paper_free, checkpoint=path, **kw)
    assert calls and any("refinement interrupted" in m for m in shown)
    assert not res.complete and res.n_computed == 0
    assert res.best_origin == "evaluation"  # the best evaluation, unrefined
    assert res.best.cost == pytest.approx(res.best_evaluation.cost, rel=1e-12)


def test_ctrl_c_during_a_direct_solve_raises_keyboard_interrupt(direct_con, paper_con, capfd, monkeypatch):
    from redres.solvers.direct.watch import IterationWatch

    real, calls = IterationWatch.eval, []

    def pressed_at_the_third_iteration(self, arg):  # inside the solve, whatever the machine's load
        calls.append(1)
        if len(calls) == 3:
            os.kill(os.getpid(), signal.SIGINT)
        return real(self, arg)

    rr.solve_direct(paper_con)  # built already
    monkeypatch.setattr(IterationWatch, "eval", pressed_at_the_third_iteration)
    signal.signal(signal.SIGINT, signal.default_int_handler)  # a background job inherits SIG_IGN
    with pytest.raises(KeyboardInterrupt):
        rr.solve_direct(paper_con)
    monkeypatch.undo()
    capfd.readouterr()  # IPOPT's own word, the watch's stop or the Python around it: the load decides
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    again = rr.solve_direct(paper_con)  # the solver is fine afterwards
    assert again.cost == pytest.approx(direct_con.cost, abs=1e-12) and again.status == direct_con.status


def test_ctrl_c_during_an_indirect_solve_stops_it(paper_free):
    rr.solve_indirect(paper_free, "paper", max_iter=2)  # build first
    t0 = time.perf_counter()
    with sigints([0.2]), pytest.raises((KeyboardInterrupt, SystemError)) as info:
        rr.solve_indirect(paper_free, "paper", epsilon=0.0, max_iter=1000)  # 14 ms per iteration
    assert time.perf_counter() - t0 < 1.5
    # inside a CasADi call the interrupt can surface as a SystemError caused by it
    assert is_interrupt(info.value)


def test_a_ctrl_c_that_surfaces_as_a_system_error_stops_the_search(
    paper_free, clean_search, tmp_path, monkeypatch
):
    from dataclasses import replace

    spec = rr.get_solver("direct")
    real, calls = spec.solve, []

    def second_call_interrupted(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            try:
                raise KeyboardInterrupt
            except KeyboardInterrupt as e:
                raise SystemError("<function DM.__array__> returned a result with an exception set") from e
        return real(*args, **kwargs)

    rr.register_solver(replace(spec, solve=second_call_interrupted))
    monkeypatch.setattr(rr, "register_solver", rr.register_solver)  # undone with the registration below
    path = tmp_path / "stage2.jsonl"
    with ctrl_c_again_on_warning(0) as shown:
        part = rr.search_initial_pose(paper_free, checkpoint=path, **SEARCH)
    assert any("search interrupted" in m for m in shown)
    assert not part.failures  # not recorded as a failed solve either
    rr.register_solver(spec)
    monkeypatch.undo()
    _check_resume(paper_free, path, part, clean_search[0])


@pytest.mark.slow
def test_ctrl_c_stops_an_indirect_search_and_a_resume_finishes_it(paper_free, tmp_path, capfd):
    clean, _ = _clean(paper_free, tmp_path / "clean.jsonl", solver="indirect")
    path = tmp_path / "stage2.jsonl"
    part, _ = _interrupted_search(paper_free, path, 0.3, 1, capfd, solver="indirect")
    _check_resume(paper_free, path, part, clean, solver="indirect")
