"""Fresh-process timings of the expert peer and of redres (the ``python -m redres.reports.expert`` CLI)."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ... import examples
from ...model.problem import Problem
from ...solvers.direct import build_direct, solve_direct
from .formulation import FORMULATIONS
from .nlp import expert_solve

__all__ = ["PROBLEMS", "benchmark", "main", "wait_for_background"]

#: The problems the CLI times, by name.
PROBLEMS: dict[str, Callable[[], Problem]] = {
    "panda": examples.panda_problem,
    "panda_pose": examples.panda_pose_problem,
}


def _since_process_start() -> float | None:
    """Seconds since this process started (Linux /proc; resolution one clock tick), or None."""
    try:
        start_ticks = int(Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()[19])
        uptime = float(Path("/proc/uptime").read_text().split()[0])
        return uptime - start_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return None


def _one_run(args: argparse.Namespace, t_after_imports: float) -> dict[str, Any]:
    """One timed solve in this process: the peer, or :func:`redres.solve_direct` with ``--redres``."""
    problem = PROBLEMS[args.problem]()
    if args.redres:
        pb = problem.replace(N=args.N)
        sol = solve_direct(pb)
        t_cost = time.perf_counter() - t_after_imports
        out = {
            "solver": "redres",
            "cost": sol.cost,
            "iterations": sol.iterations,
            "status": sol.status,
            "solve_time": sol.solve_time,
            "build_time": sol.build_time,
            "mode": "compiled" if build_direct(pb).nlpsol.name().endswith("kernels") else "interpreted",
        }
    else:
        res = expert_solve(
            problem, args.N, compiled=args.compiled, cache_dir=args.cache_dir, formulation=args.formulation
        )
        t_cost = time.perf_counter() - t_after_imports
        keys = (
            "cost",
            "iterations",
            "status",
            "solve_time",
            "build_time",
            "compile_time",
            "compile_time_once",
        )
        out = {"solver": "expert"} | {k: res[k] for k in keys}
        out["mode"] = "compiled" if args.compiled else "interpreted"
        out["formulation"] = args.formulation
    out |= {"problem": args.problem, "N": args.N, "after_imports_to_cost": t_cost}
    out["since_process_start"] = _since_process_start()
    return out


def benchmark(
    problem: str,
    runs: Sequence[tuple[str, int]],
    repeats: int = 3,
    cache_dir: str | os.PathLike | None = None,
) -> dict[str, Any]:
    """Fresh-process timings of several solvers, alternated ``repeats`` times, with load averages.

    Args:
        problem: ``"panda"`` or ``"panda_pose"``.
        runs: ``(mode, N)`` pairs. Modes: ``"expert/<formulation>"`` (interpreted),
            ``"expert/<formulation>/compiled"`` (the library compiled first into ``cache_dir``, its
            compile time reported under ``setup``), ``"redres/cold"`` (an empty ``$REDRES_CACHE``
            per run: CasADi's derivatives, and a compile started in the background, waited for
            after the run, untimed), ``"redres/second"`` (the next process in that cache: the
            kernels the cold run's background compile made), ``"redres/cached"`` (kernels compiled once into
            ``cache_dir/redres`` first) and ``"redres/cached/1"`` (the same on one thread).
        repeats: Rounds; each round runs every pair once, in order.
        cache_dir: Where the libraries and kernels go; default a fresh temporary directory.

    Returns:
        ``{"setup": {...}, "<mode>@<N>": {"runs": [...], "median": {...}}}``: each run's JSON line
        (see :func:`main`) plus ``wall`` (the whole process, measured from outside) and ``load``
        (the 1-, 5- and 15-minute load averages just before it started); medians of the numbers.
    """
    cache = Path(cache_dir) if cache_dir is not None else Path(tempfile.mkdtemp(prefix="expert_bench_"))
    cache.mkdir(parents=True, exist_ok=True)
    env0 = os.environ | {"PYTHONPATH": str(Path(__file__).resolve().parents[3])}  # the folder of redres/
    env0.pop("REDRES_CACHE", None)
    env0.pop("REDRES_THREADS", None)
    argvs: dict[str, tuple[list[str], dict]] = {}
    out: dict[str, Any] = {"problem": problem, "setup": {}}
    for mode, N in runs:
        parts, argv, env = mode.split("/"), [problem, "--N", str(N)], dict(env0)
        if parts[0] == "expert" and len(parts) in (2, 3) and parts[1] in FORMULATIONS:
            argv += ["--formulation", parts[1]]
            if parts[2:] == ["compiled"]:
                argv += ["--compiled", "--cache-dir", str(cache / "expert")]
                out["setup"][f"{mode}@{N}"] = _fresh(argv, env)  # compiles the library once
            elif parts[2:]:
                raise ValueError(f"unknown mode {mode!r}")
        elif parts[0] == "redres" and parts[1:] in (["cold"], ["second"]):
            argv.append("--redres")
            env["REDRES_CACHE"] = ""  # replaced by a fresh directory per cold run
        elif parts[0] == "redres" and parts[1:] in (["cached"], ["cached", "1"]):
            argv.append("--redres")
            env["REDRES_CACHE"] = str(cache / "redres")
            if parts[2:]:
                env["REDRES_THREADS"] = "1"
            key = f"redres/compile@{N}"
            if key not in out["setup"]:
                code = (
                    "import time, redres as rr; from redres.reports.expert.timing import PROBLEMS; "
                    f"pb = PROBLEMS[{problem!r}]().replace(N={N}); t = time.perf_counter(); "
                    "rr.compile_kernels(pb); print(time.perf_counter() - t)"
                )
                done = subprocess.run(
                    [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
                )
                out["setup"][key] = {
                    "compile_s": float(done.stdout.split()[-1]),
                    "load": list(os.getloadavg()),
                }
        else:
            raise ValueError(f"unknown mode {mode!r}")
        argvs[f"{mode}@{N}"] = (argv, env)
    for name in argvs:
        out[name] = {"runs": []}
    for _ in range(repeats):
        for name, (argv, env) in argvs.items():
            if name.startswith("redres/second@"):
                continue  # right after its cold run, in that run's cache
            if env.get("REDRES_CACHE") != "":
                out[name]["runs"].append(_fresh(argv, env))
                continue
            env = env | {"REDRES_CACHE": tempfile.mkdtemp(prefix="redres_cold_")}
            out[name]["runs"].append(_fresh(argv, env))
            waited = wait_for_background(Path(env["REDRES_CACHE"]))  # not timed: it would slow the next runs
            second = name.replace("redres/cold@", "redres/second@")
            if second in argvs:
                out[second]["runs"].append(_fresh(argvs[second][0], env) | {"background_compile_s": waited})
    for name in argvs:
        rows = out[name]["runs"]
        keys = [k for k, v in rows[0].items() if isinstance(v, float) and k != "cost"]
        out[name]["median"] = {
            k: float(np.median([r[k] for r in rows if r.get(k) is not None])) for k in keys
        }
    return out


def wait_for_background(folder: Path, limit: float = 900.0) -> float:
    """Wait until no background compile into ``folder`` runs (its lock files gone); seconds waited."""
    t = time.perf_counter()
    while any(folder.glob("*.lock")) and time.perf_counter() - t < limit:
        time.sleep(0.25)
    return time.perf_counter() - t


def _fresh(argv: list[str], env: dict) -> dict[str, Any]:
    """``python -m redres.reports.expert argv`` in a fresh process: its JSON line, ``wall`` and ``load``."""
    load = os.getloadavg()
    t = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "redres.reports.expert", *argv], env=env, capture_output=True, text=True
    )
    wall = time.perf_counter() - t
    if done.returncode != 0:
        raise RuntimeError(f"run {argv} failed: {done.stderr.strip()[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1]) | {"wall": wall, "load": list(load)}


def main(argv: Sequence[str] | None = None, t_after_imports: float | None = None) -> None:
    """The CLI: one timed solve as a JSON line, or ``--bench`` for alternating fresh processes.

    The JSON line of a solve holds ``cost`` (Q*), ``iterations``, ``status``, ``solve_time``
    (IPOPT), ``build_time``, ``compile_time`` (this process; 0 on a cached library),
    ``compile_time_once``, ``after_imports_to_cost`` (seconds from after the imports to Q* in hand:
    the problem built, the NLP built or loaded, the solve and Q* recomputed) and
    ``since_process_start`` (the same, from the process's start, /proc resolution 10 ms).
    """
    t_after_imports = time.perf_counter() if t_after_imports is None else t_after_imports
    ap = argparse.ArgumentParser(prog="python -m redres.reports.expert", description=__doc__.splitlines()[0])
    ap.add_argument("problem", choices=("panda", "panda_pose"))
    ap.add_argument("--N", type=int, default=20)
    ap.add_argument("--compiled", action="store_true", help="the compiled NLP (built once into --cache-dir)")
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("--formulation", choices=FORMULATIONS, default="tracking")
    ap.add_argument("--redres", action="store_true", help="time redres's solve_direct instead")
    ap.add_argument(
        "--bench",
        default=None,
        metavar="MODE@N,...",
        help="alternating fresh-process runs, e.g. expert/tracking@15,expert/tracking/compiled@15,"
        "redres/cold@13,redres/cached@13 (see benchmark())",
    )
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    if args.bench:
        runs = [(item.split("@")[0], int(item.split("@")[1])) for item in args.bench.split(",")]
        print(json.dumps(benchmark(args.problem, runs, repeats=args.repeats, cache_dir=args.cache_dir)))
        return
    print(json.dumps(_one_run(args, t_after_imports)))
