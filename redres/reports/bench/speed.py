"""``redres bench`` section ``speed``: build, cold and warm solves, compiled kernels and memory."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from ... import examples
from ...solvers import kernels
from ...solvers.direct import build_direct, solve_direct
from ...solvers.kernels import compile_kernels
from .common import Report, peak_rss_mb, timed

__all__ = ["SPEED_PROBLEMS", "bench_speed", "speed_child", "speed_run"]


#: The problems of :func:`bench_speed`, by name.
SPEED_PROBLEMS = {
    "paper_problem(True)": lambda: examples.paper_problem(True),
    "panda_problem()": lambda: examples.panda_problem(),
    "panda_pose_problem()": lambda: examples.panda_pose_problem(),
    "planar_problem(20)": lambda: examples.planar_problem(20),
}


def speed_run(name: str) -> dict:
    """One cold-to-warm run of a :data:`SPEED_PROBLEMS` problem (meant for a fresh process).

    The direct method with its defaults, in this process's ``$REDRES_COMPILED`` mode. Seconds:
    ``model`` (building the Model), ``nlp`` (the NLP on it), ``first_solve`` (the cold solve after
    them), ``warm_solve`` (a second solve on the built NLP); ``kernels`` is the solver's name
    (``redres_direct_kernels`` with compiled kernels); ``peak_rss_mb`` this process's peak memory.
    In ``auto`` mode without a cached entry it returns before solving.
    """

    problem = SPEED_PROBLEMS[name]()
    _, t_model = timed(lambda: (kernels.restore_model(problem), problem.model))  # as a solve gets it
    nlp, t_nlp = timed(build_direct, problem)
    out = {"problem": name, "model": t_model, "nlp": t_nlp, "build": t_model + t_nlp}
    out["kernels"] = nlp.nlpsol.name()
    if nlp.nlpsol.name() == "redres_direct" and os.environ.get("REDRES_COMPILED", "auto") == "auto":
        return out
    if out["kernels"] == "redres_direct_kernels":  # what compiling the entry took, once
        meta = json.loads(kernels.entry_path(problem).read_text())
        out["compile_s"], out["compile_cpu_s"] = float(meta["compile_s"]), float(meta["compile_cpu_s"])
    first, t_first = timed(solve_direct, problem)
    _, t_warm = timed(solve_direct, problem)
    return out | {
        "first_solve": t_first,
        "cold_total": t_model + t_nlp + t_first,
        "warm_solve": t_warm,
        "iterations": first.iterations,
        "cost": first.cost,
        "status": first.status,
        "peak_rss_mb": peak_rss_mb(),
    }


def speed_child(name: str, mode: str) -> dict | str:
    """:func:`speed_run` in a fresh Python process with ``$REDRES_COMPILED`` = ``mode``; or its error."""
    code = (
        "import json; from redres.reports.bench.speed import speed_run; "
        f"print(json.dumps(speed_run({name!r})))"
    )
    env = os.environ | {"REDRES_COMPILED": mode}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    if done.returncode != 0:
        return (done.stderr.strip().splitlines() or ["no output"])[-1]
    return json.loads(done.stdout.strip().splitlines()[-1])


def bench_speed(rep: Report) -> None:
    """Build, cold and warm solves, compiled kernels and memory, per problem.

    Every run is a fresh Python process (a cold start, nothing built before): the interpreted
    path (``REDRES_COMPILED=0``), then the compiled one on a warm cache (the kernels are
    compiled first when they are not cached, :func:`~redres.compile_kernels`; the row gives
    what that took, once). Medians of 3 runs; ``--quick``: the paper example, one run.
    """

    names = ["paper_problem(True)"] if rep.quick else list(SPEED_PROBLEMS)
    rep.data["speed"] = {}
    for name in names:
        repeats = 1 if rep.quick else 3
        entry: dict = {}
        for mode, label in (("0", "interpreted"), ("auto", "compiled")):
            if label == "compiled":
                compile_kernels(SPEED_PROBLEMS[name]())
            runs: list[dict] = []
            for _ in range(repeats):
                run = speed_child(name, mode)
                if isinstance(run, str):
                    rep.row(f"speed: {name}, {label}", f"failed: {run}")
                    break
                if "first_solve" not in run:  # auto mode found no cached kernels
                    break
                runs.append(run)
            if not runs:
                if label == "compiled":
                    rep.row(f"speed: {name}, compiled", "no kernels (no C compiler, or too large to compile)")
                continue
            keys = [k for k, v in runs[0].items() if isinstance(v, float)]
            med = {k: float(np.median([r[k] for r in runs])) for k in keys}
            entry[label] = runs[0] | med | {"runs": runs}
            rep.row(
                f"speed: {name}, {label}",
                f"build {med['build']:6.2f} s, first solve {med['first_solve']:6.3f} s "
                f"(cold {med['cold_total']:6.2f} s), warm {med['warm_solve']:6.3f} s, "
                f"{runs[0]['iterations']} it, Q* = {runs[0]['cost']:.10g}, {med['peak_rss_mb']:5.0f} MB "
                f"(median of {len(runs)})"
                + (f"; compiled once in {med['compile_s']:.1f} s" if "compile_s" in med else ""),
            )
        rep.data["speed"][name] = entry
