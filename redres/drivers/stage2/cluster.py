"""Stage 2 on an executor's workers: the problem and the compiled kernels sent once per worker.

A search hands its solves to an executor (:class:`~redres.drivers.stage2.runner.Runner`). Workers
on other hosts have their own disks, so :func:`dispatch` sends them what the client compiled
(:func:`redres.solvers.kernels.package_kernels`), by ``ship``:

- ``"auto"`` (default): on dask (``Client.get_executor()``) a worker plugin that installs the
  kernels once on every worker (those that join later too); on a ``ProcessPoolExecutor`` (this
  host, this cache folder) nothing; on any other executor the kernels with every task;
- ``"plugin"`` (dask only), ``"tasks"`` (the kernels' bytes with every task; a worker installs
  them once), ``"none"`` (workers compile their own in the background or solve interpreted).

On dask the problem itself is scattered to every worker once, not pickled with every task. Each
task reports which worker ran it, how long it took there, whether it ran on compiled kernels and
what happened to the kernels on that worker (received, loaded, discarded, compiled there):
:func:`task_facts`, gathered per worker by :func:`worker_summary`.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import socket
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from ...exceptions import InvalidOptionError
from ...model.problem import Problem
from ...solvers import kernels
from .checkpoint import Evaluation

__all__ = ["SHIP", "Dispatch", "dask_client", "dispatch", "kernel_plugin", "task_facts", "worker_summary"]

#: How a search sends the compiled kernels to its executor's workers (see the module docstring).
SHIP = ("auto", "plugin", "tasks", "none")


@dataclass
class Dispatch:
    """What every task of a search receives, and how the kernels reached the workers.

    Attributes:
        problem: The problem each task gets: the Problem, or a dask future of it (scattered once).
        package: The kernels sent with every task, or None.
        how: ``"here"`` (no executor, or threads), ``"plugin"``, ``"tasks"`` or ``"none"``.
        workers: The executor's number of workers, when it says (None otherwise).
    """

    problem: Any
    package: kernels.KernelPackage | None
    how: str
    workers: int | None


def dask_client(executor):
    """The dask ``Client`` behind an executor from ``Client.get_executor()``, or None."""
    client = getattr(executor, "_client", None)  # distributed's ClientExecutor keeps it there
    return client if type(client).__module__.startswith("distributed") else None


def kernel_plugin(package: kernels.KernelPackage):
    """A dask ``WorkerPlugin`` that installs ``package`` on every worker (once; also on workers that
    join later)."""
    from distributed import WorkerPlugin  # optional dependency: a dask executor is in use

    class KernelInstaller(WorkerPlugin):
        idempotent = True

        def __init__(self, package: kernels.KernelPackage):
            self.name = f"redres-kernels-{package.key[:16]}"
            self.package = package

        def setup(self, worker) -> None:
            kernels.install_package(self.package)

    return KernelInstaller(package)


def dispatch(
    executor, problem: Problem, ship: str = "auto", kernel_problem: Problem | None = None
) -> Dispatch:
    """Send the problem and the cached kernels of ``kernel_problem`` (default ``problem``: those
    its solves run on, :meth:`SolverSpec.kernels_of <redres.SolverSpec.kernels_of>`) to the
    executor's workers (see the module docstring).

    Raises:
        InvalidOptionError: ``ship`` is not one of :data:`SHIP`, or ``"plugin"`` without dask.
    """
    if ship not in SHIP:
        raise InvalidOptionError(f"ship_kernels must be one of {', '.join(SHIP)}, got {ship!r}")
    if executor is None or isinstance(executor, cf.ThreadPoolExecutor):
        return Dispatch(problem, None, "here", getattr(executor, "_max_workers", 1))
    client = dask_client(executor)
    if ship == "plugin" and client is None:
        raise InvalidOptionError("ship_kernels='plugin' needs a dask executor (Client.get_executor())")
    same_host = isinstance(executor, cf.ProcessPoolExecutor) and ship == "auto"
    shipped = problem if kernel_problem is None else kernel_problem
    package = None if ship == "none" or same_host else kernels.package_kernels(shipped)
    if client is None:
        how = "tasks" if package is not None else "none"
        return Dispatch(problem, package, how, getattr(executor, "_max_workers", None))
    future = client.scatter(problem, broadcast=True, hash=False)
    workers = len(client.scheduler_info().get("workers", {})) or None
    if package is not None and ship in ("auto", "plugin"):
        client.register_plugin(kernel_plugin(package))
        return Dispatch(future, None, "plugin", workers)
    return Dispatch(future, package, "tasks" if package is not None else "none", workers)


def worker_id() -> str:
    """This process as ``host:pid``."""
    return f"{socket.gethostname()}:{os.getpid()}"


def task_facts(problem: Problem, solution, started: float) -> dict:
    """What a task reports besides its solve: the worker, the task's seconds on it, whether the
    solve ran on compiled kernels, and the kernels' events on this worker."""
    compiled = solution.extras.get("kernels")
    return {
        "worker": worker_id(),
        "task_time": time.perf_counter() - started,
        "kernels": None if compiled is None else bool(compiled),
        "kernel_events": kernels.events(problem),
    }


def worker_summary(evaluations: Iterable[Evaluation], events: dict[str, list[str]]) -> dict[str, dict]:
    """Per worker: its solves, how many ran compiled and interpreted, their seconds, and what
    happened to the kernels there (``events``: per worker, the one-line events its tasks reported)."""
    out: dict[str, dict] = {}
    for e in evaluations:
        if e.worker is None:
            continue
        w = out.setdefault(e.worker, {"solves": 0, "compiled": 0, "interpreted": 0, "seconds": 0.0})
        w["solves"] += 1
        w["compiled" if e.kernels else "interpreted"] += 1
        w["seconds"] += e.task_time
    for worker, w in out.items():
        w["kernels"] = list(events.get(worker, []))
    return out
