"""``redres bench`` section ``workcell``, its levers: what each speed-up of a work-cell solve gains,
measured on the cases of :mod:`~redres.reports.bench.workcell`, and stage 2 at that scale.

Each lever is measured on a fresh Problem (nothing built in this process before) from the start
pose the pipeline finds, with the other levers as they are by default:

- **screening** (:mod:`redres.solvers.screening`): ``solve_direct(pairs="all")`` against the
  default ``pairs="screened"`` on the line past a box: wall time (build and solve), the NLP's
  pairs, iterations, Q*;
- **threads**: the interpreted step on one thread against every core
  (:func:`~redres.solvers.kernels.resolve_threads`) on the closed square's screened problem;
- **kernels**: the compile of the line's screened kernels at ``-O0`` and at the default
  :data:`~redres.solvers.kernels.build.FLAGS`, and the solve interpreted against the solve on
  the cached kernels;
- **fatrop** (:mod:`redres.solvers.direct.backends`): the line's screened problem on CasADi's
  structure-exploiting backend (it takes no compiled kernels) against IPOPT interpreted and on
  the cached kernels of the kernels row;
- **compile first** (:func:`~redres.solvers.kernels.compile_first`): on the closed square's
  screened problem in an empty cache, the quick ``-O0`` entry compiled and solved on, against
  the interpreted solve of the threads row;
- **stage 2**: the default ``search_initial_pose`` on the line past a box (n − m = 1: the sweep,
  kernels cached by the kernels row) against a dense scan of the same curve (a sweep of
  :data:`DENSE_SCAN` evaluations): wall time, Q*, the gap.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Callable
from typing import Any
from unittest import mock

import numpy as np

from ...drivers.stage2.search import search_initial_pose
from ...model.problem import Problem
from ...model.world.screening import screened_problem
from ...solvers.direct import solve_direct
from ...solvers.kernels import build as kernel_build
from ...solvers.kernels.cache import compile_first, compile_kernels
from .common import Report, load_average

__all__ = ["DENSE_SCAN", "bench_levers"]

#: Evaluations of the dense scan that stage 2's default search is compared with.
DENSE_SCAN = 64


def _solve(problem: Problem, q0, **options) -> dict:
    t = time.perf_counter()
    sol = solve_direct(problem, theta0=q0, **options)
    screening = sol.extras.get("screening")
    return {
        "seconds": time.perf_counter() - t,
        "build_s": sol.build_time,
        "solve_s": sol.solve_time,
        "iterations": sol.iterations,
        "cost": sol.cost,
        "kernels": sol.extras.get("kernels"),
        "pairs_in_nlp": None if screening is None else screening["pairs"],
        "feasible": sol.feasible,
    }


def _say(r: dict) -> str:
    kern = "kernels" if r["kernels"] else "interpreted"
    return f"{r['seconds']:.1f} s ({r['iterations']} its, Q* = {r['cost']:.6g}, {kern})"


def bench_levers(rep: Report, fresh_case: Callable[[str], tuple[Problem, np.ndarray]]) -> None:
    """The rows ``workcell lever: ...`` (see the module docstring), each case made by
    ``fresh_case(name)`` (its Problem and start pose); skipped when quick."""
    if rep.quick:
        return
    line, square = "panda line past a box (200 wp)", "panda closed square (320 wp)"
    out: dict[str, Any] = {"load": load_average()}
    rep.data["workcell_levers"] = out

    pb, q0 = fresh_case(line)
    every = _solve(pb, q0, pairs="all", compiled=False)
    screened = _solve(pb, q0, compiled=False)
    out["screening"] = {"all": every, "screened": screened}
    rep.row(
        "workcell lever: screening (line)",
        f"all pairs {_say(every)}; screened to {screened['pairs_in_nlp']} pairs {_say(screened)}: "
        f"{every['seconds'] / screened['seconds']:.1f}x",
    )

    sq, q_sq = fresh_case(square)
    sub = screened_problem(sq, set())
    one = _solve(sub, q_sq, compiled=False, threads=1)
    cores = _solve(sub, q_sq, compiled=False)
    out["threads"] = {"one": one, "default": cores}
    rep.row(
        "workcell lever: threads (square, interpreted)",
        f"one thread {_say(one)}; every core {_say(cores)}: {one['seconds'] / cores['seconds']:.1f}x",
    )

    out["compile_first"] = _compile_first(sub, q_sq, cores)
    rep.row("workcell lever: compile first (square, empty cache)", out["compile_first"]["row"])

    sub = screened_problem(pb, set())
    quick_flags = ("-O0", *kernel_build.FLAGS[1:])
    compile_s = {}
    for label, flags in (("-O0", quick_flags), (kernel_build.FLAGS[0], kernel_build.FLAGS)):
        t = time.perf_counter()
        compile_kernels(sub, force=True, flags=flags)
        compile_s[label] = time.perf_counter() - t
    interpreted = _solve(sub, q0, compiled=False)
    cached = _solve(sub, q0, compiled=None)
    out["kernels"] = {"compile_s": compile_s, "interpreted": interpreted, "cached": cached}
    rep.row(
        "workcell lever: kernels (line)",
        "compile "
        + ", ".join(f"{k} {v:.1f} s" for k, v in compile_s.items())
        + f"; interpreted {_say(interpreted)}; cached {_say(cached)}",
    )
    fatrop = _solve(sub, q0, backend="fatrop")
    out["fatrop"] = fatrop
    rep.row(
        "workcell lever: fatrop (line)",
        f"fatrop {_say(fatrop)}; IPOPT interpreted {_say(interpreted)}, on kernels {_say(cached)}",
    )

    pb, _ = fresh_case(line)
    t = time.perf_counter()
    default = search_initial_pose(pb, progress=False)
    t_default = time.perf_counter() - t
    t = time.perf_counter()
    dense = search_initial_pose(pb, "sweep", evaluations=DENSE_SCAN, progress=False)
    t_dense = time.perf_counter() - t
    gap = (default.best.cost - dense.best.cost) / abs(dense.best.cost)
    out["stage2"] = {
        "default": {"seconds": t_default, "cost": default.best.cost, "method": default.method,
                    "feasible": default.best.feasible, "evaluations": len(default.evaluations)},
        "dense": {"seconds": t_dense, "cost": dense.best.cost, "feasible": dense.best.feasible,
                  "evaluations": len(dense.evaluations)},
        "gap": gap,
    }  # fmt: skip
    rep.row(
        "workcell stage 2 (line)",
        f"default {default.method} {t_default:.1f} s, Q* = {default.best.cost:.6g} "
        f"({'feasible' if default.best.feasible else 'infeasible'}); dense scan ({DENSE_SCAN} evaluations) "
        f"{t_dense:.1f} s, Q* = {dense.best.cost:.6g}; gap {100 * gap:+.2f} %",
    )


def _compile_first(sub: Problem, q0, interpreted: dict) -> dict:
    """The quick entry of ``sub`` compiled into an empty cache and solved on, against
    ``interpreted`` (the same solve on CasADi's derivatives); no background compile after."""
    with tempfile.TemporaryDirectory(prefix="redres_first_") as cache, mock.patch.dict(os.environ):
        os.environ["REDRES_CACHE"] = os.path.join(cache, "cache")
        os.environ["REDRES_BACKGROUND_COMPILE"] = "1"
        decided = compile_first(sub)
        t = time.perf_counter()
        compile_kernels(sub, flags=kernel_build.QUICK_FLAGS)
        compile_s = time.perf_counter() - t
        os.environ["REDRES_BACKGROUND_COMPILE"] = "0"  # the solve finds the quick entry
        quick = _solve(sub, q0, compiled=None)
    first = compile_s + quick["seconds"]
    row = (
        f"compile_first={decided} (N = {sub.N}); -O0 compile {compile_s:.1f} s + {_say(quick)} = "
        f"{first:.1f} s against interpreted {_say(interpreted)}: {interpreted['seconds'] / first:.2f}x"
    )
    return {"decided": decided, "compile_s": compile_s, "quick": quick, "first_s": first, "row": row}
