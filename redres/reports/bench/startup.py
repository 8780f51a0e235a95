"""``redres bench`` section ``startup``: the first second of a process (issue 31).

Two sets of rows, every number the median of fresh Python processes:

- ``import redres``: what it adds to ``import casadi, numpy``, by ``python -X importtime`` (the
  sum of the self times of every module imported after them) and by the wall of the whole
  process (``import casadi, numpy; import redres`` against ``import casadi, numpy``, run in
  turn; ``import redres`` alone imports neither), and what a solving script imports
  (:data:`SOLVE_IMPORTS`);
- a solve of each Panda problem, phase by phase (:func:`startup_run`), with its kernels cached
  (compiled once before) and on an empty cache (no background compile): the imports, the
  problem, the model restored from the cache, the model's step (deserialized, or built
  symbolically), the NLP (on an empty cache CasADi's derivatives of it: most of its time), the
  solve (IPOPT's own time, and what the solve does around it: the start, Q* recomputed and the
  Solution), the verdict; and the whole process, measured from outside.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from functools import partial

import numpy as np

from ... import examples
from ...solvers.kernels import compile_kernels
from .common import Report, fresh_python, fresh_runs, load_average

__all__ = [
    "PHASES",
    "SOLVE_IMPORTS",
    "STARTUP_PROBLEMS",
    "STARTUP_SCRIPT",
    "bench_startup",
    "import_seconds",
    "import_walls",
    "startup_run",
]

#: The phases of a solve's row, in order (see :func:`startup_run`), and the whole process.
PHASES = (
    "imports", "problem_s", "restore", "step", "nlp", "ipopt", "around_ipopt", "verdict", "total", "wall",
)  # fmt: skip
#: The problems of the solve rows, by name.
STARTUP_PROBLEMS = {
    "panda_problem()": examples.panda_problem,
    "panda_pose_problem()": examples.panda_pose_problem,
}


def import_seconds(code: str = "import redres") -> float:
    """Seconds that ``code`` spends importing beyond ``import casadi, numpy``, in a fresh process:
    the sum of the self times that ``python -X importtime`` reports for the modules imported
    after casadi's."""
    done = subprocess.run(
        [sys.executable, "-X", "importtime", "-c", f"import casadi, numpy; {code}"],
        capture_output=True,
        text=True,
        check=True,
    )
    lines = [line for line in done.stderr.splitlines() if line.startswith("import time:")]
    start = max(i for i, line in enumerate(lines) if line.rstrip().endswith("| casadi"))
    total = 0
    for line in lines[start + 1 :]:
        self_us = line.split(":", 1)[1].split("|")[0].strip()
        if self_us.isdigit():
            total += int(self_us)
    return total / 1e6


def import_walls() -> tuple[float, float]:
    """Whole-process walls [s] of ``python -c "import casadi, numpy"`` and of the same with
    ``import redres`` after them (``import redres`` alone imports neither)."""
    out = []
    for code in ("import casadi, numpy", "import casadi, numpy; import redres"):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True)
        out.append(time.perf_counter() - t)
    return out[0], out[1]


#: What a script that solves imports: redres, its presets, the direct solver and the Solution.
SOLVE_IMPORTS = "import redres as rr; rr.examples, rr.solve_direct, rr.build_direct, rr.Solution"
#: The script of one cached solve phase by phase, for a fresh process (``{name}``: a preset of
#: :mod:`redres.examples`); it prints one JSON line (see :func:`startup_run`).
STARTUP_SCRIPT = """
import time
t = [time.perf_counter()]
import json
import numpy as np
import redres as rr
from redres.solvers import kernels
rr.solve_direct, rr.build_direct  # their modules imported here, as a solve's would be
t.append(time.perf_counter())
problem = rr.examples.{name}()
t.append(time.perf_counter())
restored = kernels.restore_model(problem)
t.append(time.perf_counter())
problem.model.step
t.append(time.perf_counter())
nlp = rr.build_direct(problem)
t.append(time.perf_counter())
sol = rr.solve_direct(problem)
t.append(time.perf_counter())
verdict = sol.verdict
t.append(time.perf_counter())
d = np.diff(t)
print(json.dumps({{
    "imports": d[0], "problem_s": d[1], "restore": d[2], "step": d[3], "nlp": d[4],
    "ipopt": sol.solve_time, "around_ipopt": d[5] - sol.solve_time, "verdict": d[6], "total": t[-1] - t[0],
    "kernels": bool(nlp.kernels), "restored": bool(restored), "feasible": bool(verdict.feasible),
    "cost": float(sol.cost),
}}))
"""


def startup_run(name: str, empty_cache: bool = False) -> dict | str:
    """One solve of a :data:`STARTUP_PROBLEMS` problem in a fresh process, phase by phase; or the
    last line of its error.

    Args:
        name: The problem's name in :data:`STARTUP_PROBLEMS`.
        empty_cache: Run in an empty ``$REDRES_CACHE`` of its own, with no background compile
            (the process a newcomer's first script is); else in this process's cache.

    Returns:
        Seconds: ``imports`` (numpy, casadi, redres and the solver's modules: a script's first
        lines), ``problem_s`` (the preset built), ``restore`` (the model stored with the cached
        kernels handed to the problem; with no entry, nothing), ``step`` (the model's one-interval
        step: deserialized from the entry, else built symbolically), ``nlp`` (the direct NLP
        built: on an empty cache mostly CasADi's derivatives of it), ``ipopt`` (the solve's own
        time), ``around_ipopt`` (the rest of :func:`~redres.solve_direct`: the start, Q*
        recomputed, the Solution), ``verdict`` (its measurement and checks); ``total`` their sum,
        ``wall`` the whole process from outside; ``kernels`` whether the kernels evaluated the
        NLP, ``restored`` whether the model was the stored one.
    """
    code = STARTUP_SCRIPT.format(name=name.removesuffix("()"))
    if not empty_cache:
        return fresh_python(code)
    with tempfile.TemporaryDirectory(prefix="redres_startup_") as folder:
        return fresh_python(code, env={"REDRES_CACHE": folder, "REDRES_BACKGROUND_COMPILE": "0"})


def bench_startup(rep: Report) -> None:
    """``import redres`` beyond casadi and numpy, and fresh-process solves phase by phase, cached
    and on an empty cache.

    Medians of 7 (imports) and 3 (solves) fresh processes, run in turn; ``--quick``: 3 and one
    solve of ``panda_problem()`` each way.
    """
    repeats = 3 if rep.quick else 7
    load = load_average()
    seconds = [import_seconds() for _ in range(repeats)]
    solve_seconds = [import_seconds(SOLVE_IMPORTS) for _ in range(repeats)]
    walls = np.array([import_walls() for _ in range(repeats)])
    base, full = np.median(walls, axis=0)
    entry: dict = {
        "load": load,
        "importtime_s": seconds,
        "importtime_solve_s": solve_seconds,
        "walls_casadi_numpy": walls[:, 0].tolist(),
        "walls_redres": walls[:, 1].tolist(),
    }
    rep.row(
        "startup: import redres",
        f"{np.median(seconds):6.3f} s beyond casadi+numpy (-X importtime); walls {full:5.2f} s with it, "
        f"{base:5.2f} s without (+{np.median(walls[:, 1] - walls[:, 0]):5.3f} s), median of {repeats}, "
        f"load {load[0] if load else float('nan'):.1f}",
    )
    rep.row(
        "startup: import what a solve needs",
        f"{np.median(solve_seconds):6.3f} s beyond casadi+numpy (-X importtime: {SOLVE_IMPORTS}), "
        f"median of {repeats}",
    )
    entry["solves"] = {}
    names = list(STARTUP_PROBLEMS)[:1] if rep.quick else list(STARTUP_PROBLEMS)
    for name in names:
        compile_kernels(STARTUP_PROBLEMS[name]())  # once; a rerun finds them cached
        for empty, label in ((False, "cached"), (True, "empty cache")):
            run = partial(startup_run, name, empty_cache=empty)
            runs = fresh_runs(rep, f"startup: {name}, {label}", run, 1 if rep.quick else 3)
            if not runs:
                continue
            med = {k: float(np.median([r[k] for r in runs])) for k in PHASES}
            entry["solves"][f"{name}, {label}"] = {"runs": runs, "median": med}
            rep.row(
                f"startup: {name}, {label}",
                f"imports {med['imports']:.3f}, problem {med['problem_s']:.3f}, "
                f"restore {med['restore']:.3f}, step {med['step']:.3f}, nlp {med['nlp']:.3f}, "
                f"ipopt {med['ipopt']:.3f} + "
                f"{med['around_ipopt']:.3f}, verdict {med['verdict']:.3f} = {med['total']:.3f} s "
                f"({med['wall']:.2f} s whole process; kernels {runs[0]['kernels']}, model restored "
                f"{runs[0]['restored']}), median of {len(runs)}",
            )
    rep.data["startup"] = entry
