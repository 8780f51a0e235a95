"""What every ``redres bench`` section shares: the report, timing helpers, fresh processes."""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

__all__ = ["Report", "fresh_python", "fresh_runs", "load_average", "peak_rss_mb", "time_to", "timed"]


def timed(fn, *a, **k):
    t = time.perf_counter()
    out = fn(*a, **k)
    return out, time.perf_counter() - t


def time_to(sol, target: float, stamps: list[float]):
    """Iterations and seconds until the history first reaches ``target``."""
    h = sol.history["cost"]
    hit = np.flatnonzero(h <= target)
    if hit.size == 0:
        return None, None
    i = int(hit[0])
    return i, (stamps[i - 1] if i > 0 else 0.0)


class Report:
    """The rows printed so far and the JSON data of a benchmark run."""

    def __init__(self, quick: bool):
        self.quick = quick
        self.rows: list[tuple[str, str]] = []
        self.data: dict = {"quick": quick}

    def row(self, name: str, text: str) -> None:
        self.rows.append((name, text))
        print(f"{name:<43} {text}", flush=True)


def peak_rss_mb() -> float:
    """This process's peak resident memory [MB]: VmHWM, which starts afresh at exec (getrusage's
    ru_maxrss keeps the forking parent's, 530 MB in a full bench run), else ru_maxrss."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def load_average() -> list[float]:
    """The 1-, 5- and 15-minute load averages of this machine (what a timing was measured under)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def fresh_python(code: str, env: dict | None = None, timeout: float | None = None) -> dict | str:
    """Run ``code`` in a fresh Python process (``env`` over this one's): the JSON of its last output
    line, with ``wall`` (the whole process, seconds) and ``load`` (just before it started); or the
    last line of its error."""
    load = load_average()
    t = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env=os.environ | (env or {}),
        timeout=timeout,
    )
    wall = time.perf_counter() - t
    if done.returncode != 0:
        return (done.stderr.strip().splitlines() or ["no output"])[-1]
    return json.loads(done.stdout.strip().splitlines()[-1]) | {"wall": wall, "load": load}


def fresh_runs(rep: Report, label: str, run: Callable[[], dict | str], repeats: int) -> list[dict]:
    """``run()`` (a :func:`fresh_python` measurement) ``repeats`` times; at its first failure the
    row ``label`` says so and the runs so far are returned."""
    runs: list[dict] = []
    for _ in range(repeats):
        got = run()
        if isinstance(got, str):
            rep.row(label, f"failed: {got}")
            break
        runs.append(got)
    return runs
