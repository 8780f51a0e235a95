"""``redres bench``: solve times, iterations, scaling, peers, and stage 2 on a cluster.

Timings are wall-clock seconds on this machine, with the load average at the time (a shared
machine's other work is part of every number). Within a process the first solve of a problem
includes its model and NLP build (``build`` says how much of it). Every section runs on CasADi's
interpreted derivatives (``REDRES_COMPILED=0``, what a first run on a cold kernel cache sees)
except :data:`COMPILED_SECTIONS`, which time the compiled kernels of
:mod:`redres.solvers.kernels` beside them (their fresh processes set their own mode).

One module per section: :mod:`~redres.reports.bench.paper` (the paper's example, the Opti
peer), :mod:`~redres.reports.bench.convergence`, :mod:`~redres.reports.bench.scaling`,
:mod:`~redres.reports.bench.speed`, :mod:`~redres.reports.bench.backends` (the NLP backends),
:mod:`~redres.reports.bench.stage2`, :mod:`~redres.reports.bench.auto`,
:mod:`~redres.reports.bench.expert` (the 7-dof expert), :mod:`~redres.reports.bench.cluster`
(a local dask cluster), :mod:`~redres.reports.bench.startup` (``import redres`` and a cached
solve's phases in fresh processes) and :mod:`~redres.reports.bench.workcell` (Cartesian-path
benchmark cases, checked by pinocchio and coal).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from ..._io import write_json
from ...exceptions import InvalidOptionError
from .auto import bench_auto
from .backends import bench_backends
from .cluster import bench_cluster
from .common import Report, load_average, peak_rss_mb
from .convergence import bench_convergence
from .expert import bench_expert
from .paper import bench_paper, bench_peer, opti_peer
from .scaling import bench_panda, bench_scaling_N, bench_scaling_n
from .speed import bench_speed, speed_run
from .stage2 import bench_stage2
from .startup import bench_startup
from .workcell import bench_workcell

__all__ = ["COMPILED_SECTIONS", "SECTIONS", "opti_peer", "run_bench", "section_names", "speed_run"]

#: The sections of ``redres bench``, in the order they run (the peer needs the paper section).
SECTIONS = (
    bench_paper,
    bench_peer,
    bench_convergence,
    bench_scaling_N,
    bench_scaling_n,
    bench_panda,
    bench_speed,
    bench_backends,
    bench_stage2,
    bench_auto,
    bench_expert,
    bench_cluster,
    bench_startup,
    bench_workcell,
)
#: The sections that time the compiled kernels; the others run interpreted (REDRES_COMPILED=0).
COMPILED_SECTIONS = (
    bench_speed,
    bench_backends,
    bench_stage2,
    bench_auto,
    bench_expert,
    bench_cluster,
    bench_startup,
    bench_workcell,
)


def section_names() -> list[str]:
    """The sections' names (``paper``, ``peer``, ...), in the order they run."""
    return [s.__name__.removeprefix("bench_") for s in SECTIONS]


def run_bench(out: Path, quick: bool = False, only: Sequence[str] | None = None) -> dict:
    """Run the sections of :data:`SECTIONS` (all, or those named in ``only``), print a table and
    write JSON to ``out``.

    Raises:
        InvalidOptionError: ``only`` names a section that does not exist.
    """
    names = section_names()
    unknown = sorted(set(only or ()) - set(names))
    if unknown:
        raise InvalidOptionError(
            f"unknown bench section(s) {', '.join(unknown)}; sections: {', '.join(names)}"
        )
    rep = Report(quick)
    rep.data["load_at_start"] = load_average()
    for name, section in zip(names, SECTIONS, strict=True):
        if only and name not in only:
            continue
        if section in COMPILED_SECTIONS:
            section(rep)
            continue
        saved = os.environ.get("REDRES_COMPILED")
        os.environ["REDRES_COMPILED"] = "0"  # what a first run on a cold kernel cache sees
        try:
            section(rep)
        finally:
            if saved is None:
                del os.environ["REDRES_COMPILED"]
            else:
                os.environ["REDRES_COMPILED"] = saved
    rep.data["peak_rss_mb"] = peak_rss_mb()
    rep.data["load_at_end"] = load_average()
    rep.row("peak memory (max RSS)", f"{rep.data['peak_rss_mb']:7.1f} MB")
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    write_json(out, rep.data)
    print(f"\nwrote {out}")
    return rep.data
