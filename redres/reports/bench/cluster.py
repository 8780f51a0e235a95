"""``redres bench`` section ``cluster``: stage 2 serial against a local dask cluster.

The Panda pose sweep and the Panda multistart, kernels compiled in the client first, run serially
(this process, the kernels cached) and on a ``LocalCluster`` of 1 and 2 worker processes whose
``$REDRES_CACHE`` are empty folders of their own (as on other hosts: the kernels reach them from
the client, :mod:`redres.drivers.stage2.cluster`). For each: the wall time of the search (the
cluster already running), the same best Q*, the solves per worker and how many ran compiled, and
the cluster's overhead per evaluation: the round trip of a task that carries an evaluation's
arguments and result but solves nothing (scheduling and transfer, on the search's own dispatch:
the problem scattered once), beside a cached solve's own time, and the slowdown of the solves
themselves on the workers. Skipped when quick or without dask.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ... import examples
from ...drivers.stage2.cluster import dispatch
from ...drivers.stage2.search import search_initial_pose
from ...model.problem import Problem
from ...solvers.kernels import compile_kernels
from .common import Report, load_average

__all__ = ["CLUSTER_SEARCHES", "bench_cluster", "echo_task", "own_cache_plugin", "task_round_trip"]

#: The searches timed: name -> (problem, method, count keyword).
CLUSTER_SEARCHES: dict[str, tuple[Callable[[], Problem], str, dict[str, Any]]] = {
    "panda_pose_problem() sweep": (examples.panda_pose_problem, "sweep", {}),
    "panda_problem() multistart": (examples.panda_problem, "multistart", {"starts": 24}),
}


def own_cache_plugin(root: str):
    """A dask worker plugin giving every worker an empty ``$REDRES_CACHE`` of its own under ``root``."""
    from distributed import WorkerPlugin  # optional dependency: this section needs dask

    class OwnCache(WorkerPlugin):
        name = "redres-own-cache"

        def __init__(self, root: str):
            self.root = root

        def setup(self, worker) -> None:
            os.environ["REDRES_CACHE"] = os.path.join(self.root, f"worker-{worker.name}")
            os.environ["REDRES_BACKGROUND_COMPILE"] = "0"

    return OwnCache(root)


def echo_task(problem, fingerprint, solver, theta0, guess_v, options) -> dict:
    """A task with a stage-1 solve's arguments and a result of its size, that solves nothing."""
    v = np.zeros((problem.N + 1, problem.n - problem.m))
    return {"cost": 0.0, "converged": True, "status": "converged", "iterations": 0, "v": v.tolist()}


def task_round_trip(executor, problem, tasks: int = 40) -> float:
    """Mean seconds from submitting an :func:`echo_task` to its result (one at a time)."""
    send = dispatch(executor, problem, "none")
    th0 = np.asarray(problem.start_pose(), float)
    guess = np.zeros((problem.N + 1, problem.n - problem.m))
    options = {"max_iter": 300, "compiled": None}
    executor.submit(echo_task, send.problem, "f", "direct", th0, guess, options).result()  # warm
    t = time.perf_counter()
    for _ in range(tasks):
        executor.submit(echo_task, send.problem, "f", "direct", th0, guess, options).result()
    return (time.perf_counter() - t) / tasks


def bench_cluster(rep: Report) -> None:
    """Serial against 1 and 2 dask workers with their own caches (see the module docstring)."""
    if rep.quick:
        return
    try:
        from distributed import Client, LocalCluster  # optional dependency
    except ImportError:
        rep.row("cluster", "skipped: dask.distributed is not installed (pip install 'redres[dist]')")
        return
    rep.data["cluster"] = {}
    for name, (make, method, kw) in CLUSTER_SEARCHES.items():
        problem = make()
        compile_kernels(problem)
        entry: dict = {}
        t = time.perf_counter()
        serial = search_initial_pose(problem, method, progress=False, **kw)
        entry["serial"] = _row(serial, time.perf_counter() - t)
        rep.row(f"cluster {name}: serial", _text(entry["serial"]))
        for workers in (1, 2):
            with (
                tempfile.TemporaryDirectory() as root,
                LocalCluster(
                    n_workers=workers, processes=True, threads_per_worker=1, dashboard_address=None
                ) as lc,
                Client(lc) as client,
            ):
                client.register_plugin(own_cache_plugin(root))
                executor = client.get_executor()
                t = time.perf_counter()
                res = search_initial_pose(problem, method, progress=False, executor=executor, **kw)
                row = _row(res, time.perf_counter() - t) | {"workers": res.workers}
                if workers == 1:
                    row["round_trip"] = task_round_trip(executor, problem)
            row["same_best"] = abs(res.best.cost - serial.best.cost) <= 1e-9 * abs(serial.best.cost)
            row["over_serial"] = row["seconds"] / entry["serial"]["seconds"]
            entry[f"{workers} workers"] = row
            rep.row(f"cluster {name}: {workers} dask worker(s)", _text(row))
        one, s = entry["1 workers"], entry["serial"]
        per = one["round_trip"]
        entry["overhead_per_evaluation"] = per
        entry["overhead_share"] = per / max(1e-9, s["task_time_mean"])
        entry["worker_solve_slowdown"] = one["task_time_mean"] / max(1e-9, s["task_time_mean"])
        rep.row(
            f"cluster {name}: overhead per evaluation",
            f"{per * 1e3:6.1f} ms round trip ({entry['overhead_share']:.1%} of a cached solve, "
            f"{s['task_time_mean'] * 1e3:.0f} ms); a solve on 1 worker took "
            f"{entry['worker_solve_slowdown']:.2f}× its serial time",
        )
        rep.data["cluster"][name] = entry


def _row(res, seconds: float) -> dict:
    solved = [e for e in res.evaluations if e.iterations > 0]
    return {
        "seconds": seconds,
        "best_cost": float(res.best.cost),
        "solves": len(solved),
        "compiled": sum(bool(e.kernels) for e in solved),
        "task_time_mean": sum(e.task_time for e in solved) / max(1, len(solved)),
        "load": load_average(),
    }


def _text(row: dict) -> str:
    ratio = f", {row['over_serial']:.2f}× serial" if "over_serial" in row else ""
    same = "" if row.get("same_best", True) else " (NOT the serial best)"
    return (
        f"{row['seconds']:6.1f} s{ratio}, {row['solves']} solves ({row['compiled']} compiled), "
        f"Q* = {row['best_cost']:.6f}{same}, load {row['load'][0] if row['load'] else float('nan'):.1f}"
    )
