"""IPOPT (CasADi's ``ipopt`` plugin, MUMPS inside): the direct method's default backend.

It takes any sparse NLP, so the transcription gives it the ``"blocks"`` layout (every node's
state, then every control). Its options are IPOPT's (https://coin-or.github.io/Ipopt/OPTIONS.html);
:data:`DEFAULT_IPOPT` holds redres's defaults, and :data:`IPOPT_STATUSES` maps IPOPT's
``return_status`` onto :data:`redres.STATUSES`.
"""

from __future__ import annotations

import re

import casadi as ca

from . import NLPBackend

__all__ = ["BACKEND", "DEFAULT_IPOPT", "IPOPT_STATUSES", "Ipopt"]

#: IPOPT options used unless overridden (``solver_options`` or ``ipopt_options``).
DEFAULT_IPOPT = {
    "print_level": 0,
    "sb": "yes",
    "tol": 1e-6,
    "acceptable_tol": 1e-5,
    "max_iter": 1000,
    "mu_strategy": "adaptive",
}

#: IPOPT's ``return_status`` -> (a word of :data:`redres.STATUSES`, a message); any other is
#: ``failed``.
IPOPT_STATUSES = {
    "Solve_Succeeded": ("converged", "IPOPT converged to the requested tolerance"),
    "Solved_To_Acceptable_Level": ("acceptable", "IPOPT stopped at its looser acceptable tolerance"),
    "Maximum_Iterations_Exceeded": ("max_iter", "IPOPT did not converge: it reached its iteration limit"),
    "Maximum_CpuTime_Exceeded": ("max_iter", "IPOPT did not converge: it reached its CPU time limit"),
    "Maximum_WallTime_Exceeded": ("max_iter", "IPOPT did not converge: it reached its wall time limit"),
    "Infeasible_Problem_Detected": (
        "infeasible",
        "IPOPT did not converge: it found the constraints locally infeasible",
    ),
    "Diverging_Iterates": ("diverged", "IPOPT did not converge: its iterates diverged"),
    "Search_Direction_Becomes_Too_Small": (
        "stalled",
        "IPOPT did not converge: its search direction became too small",
    ),
    "User_Requested_Stop": ("interrupted", "the solve was stopped"),
}


class Ipopt(NLPBackend):
    """IPOPT through CasADi's ``ipopt`` plugin."""

    name = "ipopt"
    plugin = "ipopt"
    layout = "blocks"
    kernels = True
    thread_safe = True
    watched = True
    defaults = DEFAULT_IPOPT
    statuses = IPOPT_STATUSES

    def refused(self, settings: dict, err: RuntimeError, given_as: str) -> str:
        """The message for IPOPT options that ``nlpsol`` refused, naming the option.

        CasADi names an unknown option but not one of the wrong type or value: those are found by
        trying each option alone on a one-variable NLP (only on this error path).
        """
        unknown = re.search(r"No such IPOPT option: (\S+)", str(err))
        if unknown:
            return (
                f"unknown IPOPT option {unknown.group(1)!r} in {given_as}; see the IPOPT options reference "
                "(https://coin-or.github.io/Ipopt/OPTIONS.html)"
            )
        x = ca.SX.sym("x")
        for k, v in settings.items():
            try:
                ca.nlpsol("probe", "ipopt", {"x": x, "f": x**2}, {"print_time": False, "ipopt": {k: v}})
            except RuntimeError as e:
                reason = str(e).strip().splitlines()[-1]
                return f"IPOPT refused {given_as}[{k!r}] = {v!r}: {reason} (wrong type or value)"
        return f"IPOPT refused {given_as}: {str(err).strip().splitlines()[-1]}"


BACKEND = Ipopt()
