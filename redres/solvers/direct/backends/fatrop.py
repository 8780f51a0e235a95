"""fatrop (CasADi's ``fatrop`` plugin): an interior-point method that exploits the stage structure.

fatrop factors the KKT system of an optimal-control NLP stage by stage (a Riccati recursion), so
it needs the NLP in the ``"stages"`` layout: per stage k the state x_k then the control u_k, and
per stage the dynamics x_{k+1} − F(x_k, u_k) = 0 followed by the constraints on (x_k, u_k), with
a Lagrangian Hessian that has no entry between two stages (fatrop would drop it unseen). The
transcription gives it that (:mod:`redres.solvers.direct.transcription`) and tells it the
structure (``structure_detection="manual"``, the sizes per stage). It runs on CasADi's own
derivatives: the plugin takes no derivative Functions, so the compiled kernels do not serve it.
Its options are fatrop's own
(``tol``, ``tol_acceptable``, ``max_iter``, ``mu_init``, ...); CasADi reads them only when it
solves, so :meth:`Fatrop.check` tries them on a one-variable NLP first.
"""

from __future__ import annotations

import casadi as ca

from ....exceptions import InvalidOptionError
from . import NLPBackend, Outcome, Structure

__all__ = ["BACKEND", "DEFAULT_FATROP", "FATROP_FLAGS", "FATROP_STATUSES", "Fatrop"]

#: fatrop options used unless overridden (``solver_options``): the tolerances of IPOPT's defaults.
DEFAULT_FATROP = {"print_level": 0, "tol": 1e-6, "tol_acceptable": 1e-5, "max_iter": 1000}

#: fatrop's return flag (``stats()["fatrop"]["return_flag"]``), in order, by name.
FATROP_FLAGS = (
    "Success",
    "MaxIterExceeded",
    "StopAtAcceptablePoint",
    "LocalInfeasibility",
    "LineSearchFailed",
    "ErrorInStepComputation",
    "Unknown",
)

#: fatrop's return flag -> (a word of :data:`redres.STATUSES`, a message); any other is ``failed``.
FATROP_STATUSES = {
    "Success": ("converged", "fatrop converged to the requested tolerance"),
    "StopAtAcceptablePoint": ("acceptable", "fatrop stopped at its looser acceptable tolerance"),
    "MaxIterExceeded": ("max_iter", "fatrop did not converge: it reached its iteration limit"),
    "LocalInfeasibility": (
        "infeasible",
        "fatrop did not converge: it found the constraints locally infeasible",
    ),
    "LineSearchFailed": ("stalled", "fatrop did not converge: its line search found no acceptable step"),
    "ErrorInStepComputation": ("failed", "fatrop did not converge: its step computation failed"),
}


class Fatrop(NLPBackend):
    """fatrop through CasADi's ``fatrop`` plugin, on the stage layout."""

    name = "fatrop"
    plugin = "fatrop"
    layout = "stages"
    kernels = False  # CasADi's fatrop plugin takes no derivative Functions (grad_f, jac_g, hess_lag)
    thread_safe = False  # CasADi <= 3.8 creates its solver unguarded: two threads at once can double-free
    defaults = DEFAULT_FATROP
    statuses = FATROP_STATUSES

    def nlpsol_options(self, settings: dict, structure: Structure | None) -> dict:
        """The structure per stage (``structure_detection="manual"``) and fatrop's options."""
        if structure is None:
            raise ValueError("fatrop needs the NLP's stage structure")
        return {
            "structure_detection": "manual",
            "N": structure.N,
            "nx": list(structure.nx),
            "nu": list(structure.nu),
            "ng": list(structure.ng),
            "equality": list(structure.equality),
            "fatrop": settings,
        }

    def check(self, settings: dict, given_as: str) -> None:
        """Try the options on a one-variable NLP: fatrop reads them only when it solves.

        Raises:
            InvalidOptionError: An option fatrop does not have, or of the wrong type.
        """
        if self._refusal(settings) is None:
            return
        for k, v in settings.items():
            reason = self._refusal({k: v})
            if reason is not None:
                raise InvalidOptionError(f"fatrop refused {given_as}[{k!r}] = {v!r}: {reason}")
        raise InvalidOptionError(f"fatrop refused {given_as}: {self._refusal(settings)}")

    @staticmethod
    def _refusal(settings: dict) -> str | None:
        x = ca.SX.sym("x")
        opts: dict = {
            "structure_detection": "none",
            "print_time": False,
            "fatrop": {"print_level": 0} | settings,
        }
        try:
            ca.nlpsol("probe", "fatrop", {"x": x, "f": x**2}, opts)(x0=1.0)
        except RuntimeError as e:
            return str(e).strip().splitlines()[-1].split(": ", 1)[-1]
        return None

    def outcome(self, stats: dict) -> Outcome:
        """The outcome from fatrop's return flag (``return_status`` is only 0, 1 or -1)."""
        flag = stats.get("fatrop", {}).get("return_flag")
        if int(stats.get("return_status", -1)) == -1 or not isinstance(flag, int):
            raw = "Exception"
        else:
            raw = FATROP_FLAGS[flag] if 0 <= flag < len(FATROP_FLAGS) else "Unknown"
        status, message = self.statuses.get(raw, ("failed", f"fatrop did not converge: {raw}"))
        return Outcome(raw, status, message, int(stats.get("iter_count", 0)))


BACKEND = Fatrop()
