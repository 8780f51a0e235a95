"""What one direct solve of a problem is estimated to need, and the largest a Problem accepts.

A linear model in N, fitted to direct solves (IPOPT, multiple shooting, CasADi's interpreted
derivatives) on a 2-core machine: memory ~70 MB plus 28 KB per interval at n = 3, scaled by
(n/3)^1.5; IPOPT's time per interval and iteration proportional to n times the size of the task
Jacobian (the instructions of its CasADi Function), at the largest ratio measured on the
examples. The measurements are in the README (*Measured choices*). The indirect solvers need
far less memory; compiled kernels are several times faster.
"""

from __future__ import annotations

from ..._format import duration
from ...exceptions import InvalidProblemError

__all__ = ["MEMORY_LIMIT", "TIME_LIMIT", "check_resources", "resource_estimate"]

#: Largest estimated peak memory [bytes] of a direct solve that a Problem accepts (its N is
#: refused above it, see :meth:`Problem.resource_estimate <redres.Problem.resource_estimate>`).
#: Raise it on a larger machine.
MEMORY_LIMIT = 8e9
#: Largest estimated time [s] of 10 IPOPT iterations of a direct solve that a Problem accepts.
TIME_LIMIT = 3600.0

_BASE_BYTES = 70e6
_BYTES_PER_INTERVAL = 28e3  # n = 3, scaled by (n/3)^1.5 (3- to 10-link arms and the Panda)
_SECONDS_PER_INTERVAL = 3.0e-4  # n = 3, scaled by n * instructions(J) / (3 * 38)


def resource_estimate(n: int, N: int, jacobian_instructions: int) -> dict[str, float]:
    """The estimate of :meth:`Problem.resource_estimate <redres.Problem.resource_estimate>`.

    Args:
        n: The number of joints.
        N: The number of intervals.
        jacobian_instructions: The size of the task Jacobian's Function (``n_instructions()``).

    Returns:
        ``{"memory": peak bytes, "iteration_time": seconds per IPOPT iteration,
        "solve_time": seconds of 10 IPOPT iterations}``.
    """
    iteration = N * _SECONDS_PER_INTERVAL * n * jacobian_instructions / (3 * 38)
    return {
        "memory": _BASE_BYTES + N * _BYTES_PER_INTERVAL * (n / 3) ** 1.5,
        "iteration_time": iteration,
        "solve_time": 10 * iteration,
    }


def check_resources(n: int, N: int, jacobian_instructions: int) -> None:
    """Refuse an N whose direct solve is estimated above :data:`MEMORY_LIMIT` or :data:`TIME_LIMIT`.

    Raises:
        InvalidProblemError: With the estimate, the limits and the largest N they allow.
    """
    est = resource_estimate(n, N, jacobian_instructions)
    if est["memory"] <= MEMORY_LIMIT and est["solve_time"] <= TIME_LIMIT:
        return
    one = resource_estimate(n, 1, jacobian_instructions)
    per_mem, per_time = one["memory"] - _BASE_BYTES, one["solve_time"]
    n_max = int(min((MEMORY_LIMIT - _BASE_BYTES) / per_mem, TIME_LIMIT / per_time))
    raise InvalidProblemError(
        f"N = {N} is too large for this problem: a direct solve is estimated to need "
        f"{est['memory'] / 1e9:.3g} GB of memory and {duration(est['solve_time'])} for 10 IPOPT "
        f"iterations (limits: {MEMORY_LIMIT / 1e9:g} GB, {duration(TIME_LIMIT)}); use N <= {n_max}, "
        "or raise redres.model.problem.resources.MEMORY_LIMIT / TIME_LIMIT on a larger machine"
    )
