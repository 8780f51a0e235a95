"""Two solutions of the same problem side by side (e.g. indirect vs direct)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidOptionError
from ..model.problem import describe_differences
from ..results.solution import Solution

__all__ = ["Comparison", "compare"]


@dataclass(frozen=True)
class Comparison:
    """The numbers that tell two solutions apart. ``str()`` (and ``repr()``) is a table.

    The rows show each solution's convergence, its verdict (feasible, success and the failed
    checks) and the verdict's checks in natural units (obstacles as penetration depth), measured
    at the nodes and between them (see :mod:`redres.results.verdict`).

    Attributes:
        names: Labels of the two solutions.
        rows: ``(quantity, value_a, value_b)`` in table order.
        max_theta_difference: max_k,i |θ_a − θ_b| [rad] on the common grid.
        cost_difference: Q*_a − Q*_b.
        relative_cost_difference: (Q*_a − Q*_b) / |Q*_b|; when Q*_b = 0 it is 0 if Q*_a = 0
            too, else ±inf (the sign of Q*_a − Q*_b); nan if a cost is not finite.
    """

    names: tuple[str, str]
    rows: tuple[tuple[str, float | str, float | str], ...]
    max_theta_difference: float
    cost_difference: float
    relative_cost_difference: float

    def table(self) -> str:
        """The comparison as a fixed-width text table."""
        w = max(len(r[0]) for r in self.rows)
        # the columns widen for long words (e.g. the names of several failed checks)
        c = max(
            [16, *(len(v) for r in self.rows for v in r[1:] if isinstance(v, str)), *map(len, self.names)]
        )
        fmt = lambda v: f"{v:>{c}.6g}" if isinstance(v, float) else f"{v!s:>{c}}"
        lines = [f"{'':<{w}}  {self.names[0]:>{c}}  {self.names[1]:>{c}}", "-" * (w + 4 + 2 * c)]
        lines += [f"{q:<{w}}  {fmt(a)}  {fmt(b)}" for q, a, b in self.rows]
        lines += [
            "-" * (w + 4 + 2 * c),
            f"{'cost difference (a - b)':<{w}}  {self.cost_difference:>{c}.6g}  "
            f"{100 * self.relative_cost_difference:>{c - 1}.4f}%",
            f"{'max |theta_a - theta_b| [rad]':<{w}}  {self.max_theta_difference:>{c}.6g}",
        ]
        return "\n".join(lines)

    __str__ = table

    def __repr__(self) -> str:
        return self.table()


def compare(a: Solution, b: Solution, names: tuple[str, str] | None = None) -> Comparison:
    """Compare two solutions of the same problem grid.

    Two solutions of different problems (other weights, limits, tasks: their
    :meth:`~redres.Problem.fingerprint` differs) are still compared, motion against motion, with
    a UserWarning naming what differs: their costs weigh different terms, so the cost difference
    compares unlike numbers.

    Args:
        a, b: The solutions (with their problems attached).
        names: Column labels; default the solvers' names.

    Returns:
        A :class:`Comparison`; print it for the table.

    Raises:
        InvalidOptionError: Not two Solutions, or solutions on different grids.
    """
    for s in (a, b):
        if not isinstance(s, Solution):
            raise InvalidOptionError(f"compare needs two Solutions, got {type(s).__name__}")
    if a.theta.shape != b.theta.shape or not np.allclose(a.t, b.t):
        raise InvalidOptionError(f"solutions are on different grids: {a.theta.shape} vs {b.theta.shape}")
    pa, pb = a.problem, b.problem
    if pa is not None and pb is not None and pa is not pb and pa.fingerprint() != pb.fingerprint():
        diffs = describe_differences(pa.describe(), pb.describe())
        warnings.warn(
            f"compare: the two solutions solve different problems ({'; '.join(diffs) or 'their models'}, "
            "a vs b): their costs weigh different terms, so the cost difference compares unlike numbers",
            UserWarning,
            stacklevel=2,
        )
    names = names or (a.label, b.label)
    ja, jb = a.verdict, b.verdict
    failed = lambda v: ", ".join(c.name for c in v.failed) or "-"
    rows: list[tuple[str, float | str, float | str]] = [
        ("status", a.status, b.status),
        ("converged", str(a.converged), str(b.converged)),
        ("feasible (verdict)", str(ja.feasible), str(jb.feasible)),
        ("success", str(a.success), str(b.success)),
        ("failed checks", failed(ja), failed(jb)),
        ("Q*", float(a.cost), float(b.cost)),
    ]
    rows += [(f"  {k}", float(a.cost_terms[k]), float(b.cost_terms.get(k, np.nan))) for k in a.cost_terms]
    # the verdict's checks, in natural units, at the nodes and between them
    rows += [(_label(c), c.value, jb[c.name].value if c.name in jb else np.nan) for c in ja.checks]
    rows += [
        ("iterations", float(a.iterations), float(b.iterations)),
        ("solve time [s]", float(a.solve_time), float(b.solve_time)),
    ]
    d = float(a.cost - b.cost)
    return Comparison(
        names=(names[0], names[1]),
        rows=tuple(rows),
        max_theta_difference=float(np.abs(a.theta - b.theta).max()),
        cost_difference=d,
        relative_cost_difference=_relative(d, float(b.cost)),
    )


def _label(check) -> str:
    """The row label of a verdict check: ``violation: <name> [unit]`` or ``<name> error [unit]``."""
    if check.kind in ("tracking", "orientation", "periodicity"):
        return f"{check.name} error [{check.unit}]"
    return f"violation: {check.name} [{check.unit}]"


def _relative(d: float, ref: float) -> float:
    """``d / |ref|``, with 0/0 = 0 and d/0 = ±inf (no ZeroDivisionError); nan stays nan."""
    if ref != 0:
        return d / abs(ref)
    if np.isnan(d):
        return float("nan")
    return 0.0 if d == 0 else float(np.copysign(np.inf, d))
