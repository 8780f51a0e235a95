"""The stage-2 checkpoint file: one JSON line per finished evaluation.

The first line is a header ``{"kind", "version", "fingerprint"}``; the fingerprint covers
everything that changes an evaluation (the problem, the stage-1 solver and the manifold's chart),
so a file is only ever reused for the search it was written by. Each further line is an
:class:`Evaluation`. A line that is not JSON (cut by a crash) is skipped with a warning; a line
that is JSON but not an evaluation, a binary file or a wrong header is a
:class:`~redres.FileFormatError` naming the line and the field.

What a search writes is all a line may hold: a cost that is NaN, −inf or below the problem's
:attr:`~redres.Problem.cost_floor` (0 unless a pose cost of the user's may be negative); with the
problem, a θ(t₀) of the wrong length or off the task's start (beyond ``pose_tolerance``), and node
controls ``v`` missing from a finite cost or of the wrong shape, are refused. The winner of a
search that reused lines is integrated again from its stored controls before it is returned
(:func:`redres.drivers.stage2.refine.verified`).
"""

from __future__ import annotations

import json
import math
import os
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..._io import access_error, check_write_target, open_append
from ...exceptions import FileFormatError
from ...model.problem import Problem

__all__ = ["CHECKPOINT_KIND", "CHECKPOINT_VERSION", "Checkpoint", "Evaluation", "evaluation_key"]

CHECKPOINT_KIND = "redres.checkpoint"
CHECKPOINT_VERSION = 3
#: Older versions this code reads (version 2 named ``converged`` "success" and ``start_feasible``
#: "feasible").
READS_VERSIONS = (2, 3)


def evaluation_key(alpha, branch) -> tuple:
    """The identity of an evaluation: its branch and its α rounded to 1e-10."""
    return (int(branch), *(round(float(a), 10) for a in np.atleast_1d(alpha)))


@dataclass(frozen=True)
class Evaluation:
    """One stage-1 solve from θ(t₀) = θ(α).

    Attributes:
        alpha: Manifold coordinates α, shape (n − m,).
        branch: The manifold branch (elbow sign or component index).
        theta0: The initial pose [rad], shape (n,).
        cost: Q*_min(α) (inf where the solve failed or no pose has this α).
        converged: Whether the stage-1 solver met its convergence test.
        status: The stage-1 status (:data:`redres.STATUSES`), or ``unreachable``,
            ``infeasible start``, ``error: ...``.
        start_feasible: Whether θ(t₀) itself is within the joint limits and clear of obstacles.
        iterations: Iterations of the stage-1 solve.
        solve_time: Seconds of the stage-1 solve.
        v: The optimal node controls V (N+1, n − m) as nested lists (kept for warm starts), or None.
        feasible: Whether the motion keeps the limits the problem penalizes (its verdict with the
            unpenalized checks off, :func:`redres.drivers.feasible.penalized_tolerances`), or
            None: not judged.
        violation: The verdict's worst violation in multiples of its tolerance (<= 1 when
            feasible; :func:`redres.drivers.feasible.worst_violation`), or None: not judged.
        worker: The process that solved it (``host:pid``), or None.
        task_time: Seconds of the task on its worker, the solve and what surrounds it.
        kernels: Whether the solve ran on compiled kernels (None: not known).
    """

    alpha: tuple[float, ...]
    branch: int
    theta0: tuple[float, ...]
    cost: float
    converged: bool
    status: str
    start_feasible: bool
    iterations: int = 0
    solve_time: float = 0.0
    v: list | None = field(default=None, repr=False, compare=False)
    feasible: bool | None = None
    violation: float | None = None
    worker: str | None = field(default=None, compare=False)
    task_time: float = field(default=0.0, compare=False)
    kernels: bool | None = field(default=None, compare=False)

    @property
    def success(self) -> bool:
        """Whether the solve ``converged`` **and** its motion is ``feasible`` (as on a Solution)."""
        return bool(self.converged and self.feasible)

    @property
    def key(self) -> tuple:
        """:func:`evaluation_key` of this evaluation."""
        return evaluation_key(self.alpha, self.branch)

    def record(self) -> dict:
        """The JSON-able dict of one checkpoint line."""
        return asdict(self) | {"alpha": list(self.alpha), "theta0": list(self.theta0)}

    @classmethod
    def from_record(
        cls, rec, version: int = CHECKPOINT_VERSION, problem: Problem | None = None
    ) -> Evaluation:
        """An Evaluation from a checkpoint line's dict, every field checked (against ``problem``
        too when given: see the module docstring).

        Raises:
            ValueError: A field is missing, unknown, of the wrong type or an impossible value (the
                message names it).
        """
        if not isinstance(rec, dict):
            raise ValueError(f"a line must be a JSON object, got {type(rec).__name__}")
        if version == 2 and "success" in rec:
            rec = {
                ("converged" if k == "success" else "start_feasible" if k == "feasible" else k): x
                for k, x in rec.items()
            }
        names = set(cls.__dataclass_fields__)
        if set(rec) - names:
            raise ValueError(f"unknown field(s) {sorted(set(rec) - names)}")
        missing = {"alpha", "branch", "theta0", "cost", "converged", "status", "start_feasible"} - set(rec)
        if missing:
            raise ValueError(f"missing field(s) {sorted(missing)}")
        num = lambda v: isinstance(v, int | float) and not isinstance(v, bool)
        vec = lambda v: isinstance(v, list) and all(num(x) and math.isfinite(x) for x in v)
        checks = {
            "alpha": vec(rec["alpha"]) and len(rec["alpha"]) > 0,
            "branch": isinstance(rec["branch"], int) and not isinstance(rec["branch"], bool),
            "theta0": vec(rec["theta0"]),
            "cost": num(rec["cost"]) and not math.isnan(rec["cost"]) and rec["cost"] > -math.inf,
            "converged": isinstance(rec["converged"], bool),
            "status": isinstance(rec["status"], str),
            "start_feasible": isinstance(rec["start_feasible"], bool),
            "iterations": isinstance(rec.get("iterations", 0), int),
            "solve_time": num(rec.get("solve_time", 0.0)),
            "v": rec.get("v") is None or (isinstance(rec["v"], list) and all(vec(r) for r in rec["v"])),
            "feasible": rec.get("feasible") is None or isinstance(rec["feasible"], bool),
            "violation": rec.get("violation") is None
            or (num(rec["violation"]) and not math.isnan(rec["violation"]) and rec["violation"] >= 0),
            "worker": rec.get("worker") is None or isinstance(rec["worker"], str),
            "task_time": num(rec.get("task_time", 0.0)),
            "kernels": rec.get("kernels") is None or isinstance(rec["kernels"], bool),
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"field {bad[0]!r} has the wrong type or value: {rec.get(bad[0])!r:.80}")
        e = cls(**(rec | {"alpha": tuple(rec["alpha"]), "theta0": tuple(rec["theta0"])}))
        if problem is not None:
            _check_evaluation(e, problem)
        return e


def _check_evaluation(e: Evaluation, problem: Problem) -> None:
    """Refuse what a search of ``problem`` cannot have written (ValueError naming the field)."""
    if e.cost < problem.cost_floor:
        raise ValueError(
            f"field 'cost' is {e.cost!r}, below {problem.cost_floor:g}: every term of this problem's Q* "
            "is >= 0, so no solve wrote it"
        )
    n, shape = problem.n, (problem.N + 1, problem.n - problem.m)
    if len(e.theta0) != n and not (len(e.theta0) == 0 and not np.isfinite(e.cost)):
        raise ValueError(f"field 'theta0' has {len(e.theta0)} entries, the problem has n = {n} joints")
    if len(e.theta0):
        gap = float(np.linalg.norm(problem.task_error(np.asarray(e.theta0), problem.t0)))
        if not gap <= problem.pose_tolerance:
            raise ValueError(
                f"field 'theta0' puts the end effector {gap:.3g} from the task's start x(t0) (tolerance "
                f"pose_tolerance = {problem.pose_tolerance:g}): not a pose on the manifold this search "
                "evaluates"
            )
    if e.v is None:
        if np.isfinite(e.cost):
            raise ValueError(
                "field 'v' is null, but a solved evaluation (finite cost) keeps its node controls"
            )
        return
    widths = sorted({len(row) for row in e.v})
    if len(e.v) != shape[0] or widths != [shape[1]]:
        raise ValueError(
            f"field 'v' has {len(e.v)} row(s) of {'/'.join(map(str, widths)) or 0} entries; the problem's "
            f"node controls have shape {shape}"
        )


class Checkpoint:
    """A JSON-lines file of finished evaluations, appended to as they finish.

    Args:
        path: The file (created with its header if missing or empty), or None for no file.
        fingerprint: The search's fingerprint; a file with another one is refused.
        problem: The problem of the search, whose shapes, task start and cost floor each line is
            checked against; None checks the types only.

    Attributes:
        done: The evaluations read from the file and added since, by :func:`evaluation_key`.
        lines: The line number of each evaluation read from the file (and not solved again), by key.
    """

    def __init__(self, path, fingerprint: str, problem: Problem | None = None):
        self.path = None if path is None else Path(path)
        self.fingerprint = fingerprint
        self.done: dict[tuple, Evaluation] = {}
        self.lines: dict[tuple, int] = {}
        if self.path is None:
            return
        header = {"kind": CHECKPOINT_KIND, "version": CHECKPOINT_VERSION, "fingerprint": fingerprint}
        check_write_target(self.path, "write the checkpoint")  # a regular file of this user's
        if not self.path.exists() or self.path.stat().st_size == 0:
            self._append(header)
            return
        try:
            text = self.path.read_bytes().decode("utf-8")
        except UnicodeDecodeError as e:
            raise FileFormatError(f"{self.path}: not a redres checkpoint (not a text file)") from e
        except OSError as e:
            raise access_error(self.path, e, "read the checkpoint") from e
        lines = text.splitlines()
        try:
            head = json.loads(lines[0])
        except (json.JSONDecodeError, IndexError) as e:
            raise FileFormatError(f"{self.path}: not a redres checkpoint (bad header)") from e
        if not isinstance(head, dict) or head.get("kind") != CHECKPOINT_KIND:
            raise FileFormatError(f"{self.path}: not a redres checkpoint (its first line is not the header)")
        version = head.get("version")
        if version not in READS_VERSIONS:
            raise FileFormatError(
                f"{self.path}: checkpoint version {version!r}; this redres reads "
                f"{', '.join(map(str, READS_VERSIONS))} (start a new file)"
            )
        if head.get("fingerprint") != fingerprint:
            raise FileFormatError(
                f"{self.path}: the checkpoint belongs to another problem, solver or manifold chart; "
                "use a new file"
            )
        for i, line in enumerate(lines[1:], start=2):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError as err:
                warnings.warn(
                    f"{self.path}: line {i} is corrupt or truncated and was skipped ({err})", stacklevel=3
                )
                continue
            try:
                ev = Evaluation.from_record(rec, version, problem)
            except ValueError as err:
                raise FileFormatError(f"{self.path}: line {i} is not a stage-2 evaluation: {err}") from err
            self.done[ev.key] = ev
            self.lines[ev.key] = i
        if not text.endswith("\n"):  # a line cut by a crash: start the next one on its own line
            self._write(self.path, "\n")

    def _append(self, record: dict) -> None:
        if self.path is not None:
            self._write(self.path, json.dumps(record) + "\n")

    @staticmethod
    def _write(path: Path, text: str) -> None:
        with open_append(path, "write the checkpoint") as f:
            try:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            except OSError as e:
                raise access_error(path, e, "write the checkpoint") from e

    def add(self, e: Evaluation) -> None:
        """Record a finished evaluation (in memory and, with a file, as one appended line)."""
        self.done[e.key] = e
        self.lines.pop(e.key, None)  # not the file's line any more
        self._append(e.record())
