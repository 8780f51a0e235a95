"""Where and when a motion's verdict fails, as the figures mark it: plain numpy, no matplotlib.

:func:`marks_of` splits every check of a :class:`~redres.Verdict` into its rows (a joint's upper
or lower limit, an obstacle's pair with a robot point, link or capsule, the end effector's
tracking, a joint's seam) and says, at each instant the verdict measures (the nodes and the
samples between them, :func:`redres.results.measurement.measure`), whether that row is beyond its
tolerance. A check fails exactly when one of its rows is beyond at some instant, so the figures
of :mod:`redres.reports.plot` that draw these marks show what the verdict says, where it says it:

- :attr:`Fault.points`: the robot points to mark at an instant (a joint, a link's two ends, a
  capsule's core ends, the end effector);
- :meth:`Marks.spans`: the stretches of time a row (or a check) is beyond its tolerance;
- :meth:`Marks.headline`: ``"feasible"`` or ``"infeasible: <failed checks>"``.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import TYPE_CHECKING

import numpy as np

from ..results.verdict import Tolerances, Verdict

if TYPE_CHECKING:
    from ..model.problem import Problem
    from ..results.solution import Solution

__all__ = ["Fault", "Marks", "marks_of"]


@dataclass(frozen=True)
class Fault:
    """One row of a failed check: what is beyond its tolerance, and when.

    Attributes:
        check: The :class:`~redres.results.verdict.Check`'s name (``joint_limits``, an obstacle's
            name, ``velocity_limits``, ``tracking``, ``periodicity``, ...).
        kind: Its :class:`~redres.Tolerances` field (``obstacles`` for an obstacle).
        what: The row, spelled as :attr:`Check.detail <redres.results.verdict.Check.detail>`
            spells it: ``"joint1 lower"``, ``"joint3 rate upper"``, ``"point link2_end"``,
            ``"capsule forearm"``, ``"ee"`` (tracking, orientation, axis), ``"joint2"`` (periodicity).
        joint: The joint's index for a limit, rate, acceleration or seam row; else None.
        points: The robot points the row concerns (a joint, an obstacle's point, a link's or
            capsule's two ends, two capsules' four, the end effector), to be marked on the arm;
            empty when none can be named.
        links: Pairs of robot points whose segment the row concerns, to be drawn along: the link
            a joint moves (the joint to the next point of the chain), a segment obstacle's link,
            each capsule's core.
        over: Shape (K,): whether the row is beyond its tolerance at each of :attr:`Marks.t`.
        worst: The index into :attr:`Marks.t` of the row's largest violation.
    """

    check: str
    kind: str
    what: str
    joint: int | None
    points: tuple[str, ...]
    links: tuple[tuple[str, str], ...]
    over: np.ndarray
    worst: int

    @property
    def label(self) -> str:
        """``"<check>: <what>"`` (the check alone when it has one row of the same name)."""
        return self.check if self.what in ("", self.check) else f"{self.check}: {self.what}"


@dataclass(frozen=True)
class Marks:
    """The failed rows of a motion's verdict at the instants it measures.

    Attributes:
        t: The verdict's instants [s], shape (K,) (the nodes and the samples between them).
        theta: The poses there [rad], shape (K, n).
        faults: Every row beyond its tolerance somewhere (none when the verdict holds).
        verdict: The verdict (at the solution's tolerances).
    """

    t: np.ndarray
    theta: np.ndarray
    faults: tuple[Fault, ...]
    verdict: Verdict

    @property
    def feasible(self) -> bool:
        """Whether the verdict holds."""
        return self.verdict.feasible

    def headline(self) -> str:
        """``"feasible"``, or ``"infeasible: "`` and the failed checks' names."""
        failed = [c.name for c in self.verdict.failed]
        return "feasible" if not failed else "infeasible: " + ", ".join(failed)

    def index(self, t: float) -> int:
        """The index of the instant nearest to ``t`` [s]."""
        return int(np.argmin(np.abs(self.t - t)))

    def at(self, k: int) -> list[Fault]:
        """The rows beyond their tolerance at instant ``k``."""
        return [f for f in self.faults if f.over[k]]

    def where(self, kinds: tuple[str, ...] | None = None, joint: int | None = None) -> list[Fault]:
        """The rows of the given tolerance ``kinds`` (None: all) and, if given, of one joint."""
        return [
            f
            for f in self.faults
            if (kinds is None or f.kind in kinds) and (joint is None or f.joint == joint)
        ]

    def spans(self, over: np.ndarray) -> list[tuple[float, float]]:
        """The stretches of time where ``over`` (K,) holds, each ``(start, end)`` [s]: a run of
        instants, widened by half the spacing of the instants on each side (within t₀ … t_f), so
        that a single instant is a stretch too."""
        over = np.asarray(over, bool)
        if not over.any():
            return []
        half = 0.5 * float(np.min(np.diff(self.t))) if self.t.size > 1 else 0.0
        edges = np.diff(np.concatenate([[0], over.astype(int), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
        lo, hi = float(self.t[0]), float(self.t[-1])
        return [
            (max(lo, float(self.t[a]) - half), min(hi, float(self.t[b]) + half))
            for a, b in zip(starts, ends, strict=True)
        ]

    def instants(self, shown=()) -> list[int]:
        """The instants at which to show the failures, beyond those ``shown`` (indices into
        :attr:`t`): each failed check's worst (its ``worst_time``), then the worst of each row
        that none of these shows, in order and without repeats."""
        out: list[int] = []
        for c in self.verdict.failed:
            k = self.index(c.worst_time if c.worst_time is not None else float(self.t[-1]))
            if k not in out and k not in shown:
                out.append(k)
        for f in self.faults:
            if not f.over[[*shown, *out]].any():
                out.append(f.worst)
        return out


def _joint_point(problem: Problem, i: int) -> tuple[str, ...]:
    """The robot point at joint ``i`` (``joint<i+1>``, or the joint's own name), or none."""
    names = set(problem.robot.point_names)
    for p in (f"joint{i + 1}", problem.robot.joint_names[i]):
        if p in names:
            return (p,)
    return ()


def _joint_link(problem: Problem, i: int) -> tuple[tuple[str, str], ...]:
    """The link joint ``i`` moves: its point to the next point of the chain, or none."""
    chain = list(problem.robot.points(np.zeros(problem.n)))
    at = _joint_point(problem, i)
    if not at or at[0] not in chain or chain.index(at[0]) + 1 >= len(chain):
        return ()
    return ((at[0], chain[chain.index(at[0]) + 1]),)


def _end_effector(problem: Problem) -> tuple[str, ...]:
    names = problem.robot.point_names
    return ("ee",) if "ee" in names else (tuple(problem.robot.points(np.zeros(problem.n)))[-1:])


def _pair_points(problem: Problem) -> dict[str, tuple[str, ...]]:
    """The robot points of every obstacle pair's name: a point or segment obstacle's own points,
    a capsule's core ends, a pair of capsules' four ends."""
    out: dict[str, tuple[str, ...]] = {}
    caps = tuple(problem.capsules or ())
    for c in caps:
        out[f"capsule {c.name}"] = tuple(c.points)
    for a, b in combinations(caps, 2):
        out[f"capsules {a.name}-{b.name}"] = (*a.points, *b.points)
        out[f"capsules {b.name}-{a.name}"] = (*b.points, *a.points)
    for ob in problem.obstacles:
        if hasattr(ob, "links") and not getattr(ob, "paper_measure", False):  # against capsules: above
            continue
        try:
            out.setdefault(ob.location, tuple(ob.robot_points))
        except (AttributeError, NotImplementedError):  # an obstacle that names no robot points
            pass
    return out


def _row(check, kind, what, joint, points, links, series, tol) -> list[Fault]:
    """The row of a violation series (K,) (negative: clear; NaN: not finite, beyond), if it is
    beyond ``tol`` anywhere."""
    s = np.where(np.isnan(series), np.inf, np.asarray(series, float))
    over = s > tol
    return [Fault(check, kind, what, joint, points, links, over, int(np.argmax(s)))] if over.any() else []


def _limit_rows(x, bounds, tol, check, word, problem) -> list[Fault]:
    """Rows of a limit check on x (n, K): each joint's upper and lower side beyond ``tol``."""
    lo, hi = (np.asarray(b, float) for b in bounds)
    names = problem.robot.joint_names
    rows = []
    with np.errstate(invalid="ignore"):
        for i in range(problem.n):
            at, link = _joint_point(problem, i), _joint_link(problem, i)
            for side, ex in (("upper", x[i] - hi[i]), ("lower", lo[i] - x[i])):
                rows += _row(check, check, f"{names[i]} {word}{side}", i, at, link, ex, tol)
    return rows


def marks_of(sol: Solution) -> Marks | None:
    """The failed rows of ``sol``'s verdict, at the instants the verdict measures.

    Returns:
        The :class:`Marks`, or None for a Solution whose controls do not fit its problem (poses
        only, as a figure may be given): its verdict cannot be measured.
    """
    pb = sol.problem
    if pb is None or np.shape(sol.v) != (pb.N + 1, pb.n - pb.m) or np.shape(sol.theta) != (pb.N + 1, pb.n):
        return None
    m = sol.measurement  # the verdict's own measurement (made once per solution)
    tol = Tolerances.of(sol.tolerances)
    verdict = sol.verdict
    K = m.t.size
    faults: list[Fault] = []
    if pb.joint_limits is not None:
        faults += _limit_rows(m.joint, pb.joint_limits, tol.joint_limits, "joint_limits", "", pb)
    pair_points = _pair_points(pb)
    row = 0
    for ob, pairs in zip(pb.obstacles, pb.obstacle_pairs, strict=True):
        for j, pair in enumerate(pairs):
            pts = pair_points.get(pair, ())
            links = tuple((pts[a], pts[a + 1]) for a in range(0, len(pts) - 1, 2))
            faults += _row(ob.name, "obstacles", pair, None, pts, links, m.depth[row + j], tol.obstacles)
        row += len(pairs)
    if pb.velocity_limits is not None:
        faults += _limit_rows(m.rate, pb.velocity_limits, tol.velocity_limits, "velocity_limits", "rate ", pb)
    if pb.acceleration_limits is not None and m.acceleration is not None:
        lim = tol.acceleration_limits
        faults += _limit_rows(
            m.acceleration, pb.acceleration_limits, lim, "acceleration_limits", "acceleration ", pb
        )
    ee = _end_effector(pb)
    faults += _row("tracking", "tracking", "ee", None, ee, (), m.position, tol.tracking)
    if m.orientation is not None:
        kind = "axis" if pb.task.has_axis else "orientation"
        faults += _row(kind, kind, "ee", None, ee, (), m.orientation, getattr(tol, kind))
    names = pb.robot.joint_names
    for name, jump in (("periodicity", m.periodicity), ("rate_periodicity", m.rate_jump)):
        for i, x in enumerate(np.asarray(jump if jump is not None else (), float)):
            seam = np.full(K, -np.inf)
            seam[-1] = x  # the seam: where the cycle restarts, at t_f
            faults += _row(name, name, names[i], i, _joint_point(pb, i), (), seam, getattr(tol, name))
    return Marks(
        t=np.asarray(m.t, float), theta=np.asarray(m.joint, float).T, faults=tuple(faults), verdict=verdict
    )
