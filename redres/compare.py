"""Two solutions of the same problem side by side (e.g. indirect vs direct)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .exceptions import InvalidOptionError
from .solution import Solution

__all__ = ["Comparison", "compare"]


@dataclass(frozen=True)
class Comparison:
    """The numbers that tell two solutions apart. ``str()`` (and ``repr()``) is a table.

    Attributes:
        names: Labels of the two solutions.
        rows: ``(quantity, value_a, value_b)`` in table order.
        max_theta_difference: max_k,i |θ_a − θ_b| [rad] on the common grid.
        cost_difference: Q*_a − Q*_b.
        relative_cost_difference: (Q*_a − Q*_b) / |Q*_b|.
    """

    names: tuple[str, str]
    rows: tuple[tuple[str, float | str, float | str], ...]
    max_theta_difference: float
    cost_difference: float
    relative_cost_difference: float

    def table(self) -> str:
        """The comparison as a fixed-width text table."""
        w = max(len(r[0]) for r in self.rows)
        fmt = lambda v: f"{v:>16.6g}" if isinstance(v, float) else f"{v!s:>16}"
        lines = [f"{'':<{w}}  {self.names[0]:>16}  {self.names[1]:>16}", "-" * (w + 36)]
        lines += [f"{q:<{w}}  {fmt(a)}  {fmt(b)}" for q, a, b in self.rows]
        lines += [
            "-" * (w + 36),
            f"{'cost difference (a - b)':<{w}}  {self.cost_difference:>16.6g}  "
            f"{100 * self.relative_cost_difference:>15.4f}%",
            f"{'max |theta_a - theta_b| [rad]':<{w}}  {self.max_theta_difference:>16.6g}",
        ]
        return "\n".join(lines)

    __str__ = table

    def __repr__(self) -> str:
        return self.table()


def compare(a: Solution, b: Solution, names: tuple[str, str] | None = None) -> Comparison:
    """Compare two solutions of the same problem grid.

    Args:
        a, b: The solutions (with their problems attached).
        names: Column labels; default the solvers' names.

    Returns:
        A :class:`Comparison`; print it for the table.
    """
    for s in (a, b):
        if not isinstance(s, Solution):
            raise InvalidOptionError(f"compare needs two Solutions, got {type(s).__name__}")
    if a.theta.shape != b.theta.shape or not np.allclose(a.t, b.t):
        raise InvalidOptionError(f"solutions are on different grids: {a.theta.shape} vs {b.theta.shape}")
    names = names or (a.solver, b.solver)
    rows: list[tuple[str, float | str, float | str]] = [
        ("status", a.status, b.status),
        ("Q*", float(a.cost), float(b.cost)),
    ]
    rows += [(f"  {k}", float(a.cost_terms[k]), float(b.cost_terms.get(k, np.nan))) for k in a.cost_terms]
    rows += [
        ("periodicity error [rad]", a.periodicity_error, b.periodicity_error),
        ("tracking error", a.tracking_error, b.tracking_error),
    ]
    va, vb = a.violations(), b.violations()
    rows += [(f"violation: {k}", va[k], vb.get(k, np.nan)) for k in va]
    rows += [
        ("iterations", float(a.iterations), float(b.iterations)),
        ("solve time [s]", float(a.solve_time), float(b.solve_time)),
    ]
    d = float(a.cost - b.cost)
    return Comparison(
        names=tuple(names),
        rows=tuple(rows),
        max_theta_difference=float(np.abs(a.theta - b.theta).max()),
        cost_difference=d,
        relative_cost_difference=d / abs(b.cost),
    )
