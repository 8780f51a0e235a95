"""``redres bench`` section ``backends``: the direct method's NLP backends on one transcription.

Every run is a fresh Python process (:func:`~redres.reports.bench.common.fresh_python`): the
build (model and NLP), the first solve and a second one on the built NLP, the iterations and Q*,
with the load average just before it started. IPOPT runs interpreted (``REDRES_COMPILED=0``) and
on the compiled kernels (cached first); fatrop runs on CasADi's derivatives (its CasADi plugin
takes no derivative Functions, so the kernels cannot serve it).
"""

from __future__ import annotations

import time
from functools import partial

import numpy as np

from ... import examples
from ...solvers.direct import build_direct, solve_direct
from ...solvers.kernels import compile_kernels
from .common import Report, fresh_python, fresh_runs

__all__ = ["BACKEND_PROBLEMS", "BACKEND_RUNS", "backend_run", "bench_backends"]

#: The problems of the section, by name.
BACKEND_PROBLEMS = {
    "paper_problem()": lambda: examples.paper_problem(),
    "panda_problem()": lambda: examples.panda_problem(),
    "panda_pose_problem()": lambda: examples.panda_pose_problem(),
}
#: (label, backend, $REDRES_COMPILED) of each row.
BACKEND_RUNS = (
    ("ipopt, interpreted", "ipopt", "0"),
    ("ipopt, kernels cached", "ipopt", "1"),
    ("fatrop", "fatrop", "0"),
)


def backend_run(problem: str, backend: str) -> dict:
    """One run in this process (meant for a fresh one): seconds of the build, the first and the
    second solve, iterations, Q*, status."""
    t = time.perf_counter()
    pb = BACKEND_PROBLEMS[problem]()
    nlp = build_direct(pb, backend=backend)
    build = time.perf_counter() - t
    t = time.perf_counter()
    first = solve_direct(pb, backend=backend)
    t_first = time.perf_counter() - t
    t = time.perf_counter()
    solve_direct(pb, backend=backend)
    t_warm = time.perf_counter() - t
    return {
        "build": build,
        "first_solve": t_first,
        "warm_solve": t_warm,
        "iterations": first.iterations,
        "cost": first.cost,
        "status": first.status,
        "kernels": bool(nlp.kernels),
    }


def bench_backends(rep: Report) -> None:
    """Each backend on each problem in fresh processes, medians of 3 (``--quick``: the paper's
    example, one run each)."""
    problems = list(BACKEND_PROBLEMS)[:1] if rep.quick else list(BACKEND_PROBLEMS)
    repeats = 1 if rep.quick else 3
    rep.data["backends"] = {}
    for problem in problems:
        compile_kernels(BACKEND_PROBLEMS[problem]())
        entry: dict = {}
        for label, backend, mode in BACKEND_RUNS:
            code = (
                "import json; from redres.reports.bench.backends import backend_run; "
                f"print(json.dumps(backend_run({problem!r}, {backend!r})))"
            )
            env = {"REDRES_COMPILED": mode, "REDRES_BACKGROUND_COMPILE": "0"}
            runs = fresh_runs(rep, f"backends: {problem}, {label}", partial(fresh_python, code, env), repeats)
            if not runs:
                continue
            med = {k: float(np.median([r[k] for r in runs])) for k in ("build", "first_solve", "warm_solve")}
            loads = [r["load"][0] for r in runs if r["load"]]
            entry[label] = runs[0] | med | {"runs": runs, "load": [min(loads), max(loads)] if loads else []}
            rep.row(
                f"backends: {problem}, {label}",
                f"build {med['build']:6.3f} s, first solve {med['first_solve']:6.3f} s, again "
                f"{med['warm_solve']:6.3f} s, {runs[0]['iterations']} it, Q* = {runs[0]['cost']:.10g} "
                f"({runs[0]['status']}; load {min(loads):.1f}–{max(loads):.1f}, median of {len(runs)})",
            )
        rep.data["backends"][problem] = entry
