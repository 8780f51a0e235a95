"""``redres bench`` section: Q*(N), its limit, and the time to 1e-4 of it beside the Opti peer's."""

from __future__ import annotations

from typing import Any

import numpy as np

from ... import examples
from ...drivers.convergence import convergence_study
from .common import Report
from .paper import opti_peer

__all__ = ["bench_convergence"]


def bench_convergence(rep: Report) -> None:
    """Q*(N) for both paper examples, the Richardson limit, the error at the default N, and the
    time to reach 1e-4 relative error of the limit, beside the hand-written Opti peer's.

    The peer (:func:`opti_peer`, its controls constant per interval and projected at every RK4
    stage) starts from the same projected θ₀; it is run on the coarsest grids only, from the
    coarsest up, until it is within 1e-4 of the limit.
    """
    Ns = (50, 100, 200) if rep.quick else (50, 100, 200, 400, 800)
    rep.data["convergence"] = {}
    for constrained in (False, True):
        var = "constrained" if constrained else "unconstrained"
        study = convergence_study(examples.paper_problem(constrained), Ns)
        hit = study.first_within(1e-4) if np.isfinite(study.limit) else None  # no limit: study.reason
        entry = {
            "N": list(study.N),
            "cost": list(study.cost),
            "iterations": list(study.iterations),
            "seconds": list(study.seconds),
            "limit": study.limit,
            "order": study.order,
            "reason": study.reason,
            "error_at_N100": float(study.relative_error[list(study.N).index(100)]),
            "to_1e-4": None if hit is None else {"N": hit[0], "seconds": hit[1]},
        }
        rep.row(
            f"convergence {var}: Q*(N)",
            " ".join(f"{q:.7f}" for q in study.cost) + f" (N = {', '.join(map(str, study.N))})",
        )
        rep.row(
            f"convergence {var}: limit, order",
            f"{study.limit:.7f}, p = {study.order:.2f}; error at N = 100: {entry['error_at_N100']:.2e}",
        )
        if not rep.quick:
            peer: list[dict[str, Any]] = []
            for N in (25, 50, 100):
                t_peer, c_peer, it_peer, st_peer = opti_peer(examples.paper_problem(constrained, N=N))
                err = abs(c_peer - study.limit) / abs(study.limit)
                peer.append(
                    {"N": N, "seconds": t_peer, "cost": c_peer, "iterations": it_peer, "status": st_peer}
                    | {"error": err}
                )
                if err <= 1e-4:
                    break
            entry["peer"] = peer
            if hit is not None and peer[-1]["error"] <= 1e-4:
                entry["peer_over_redres_to_1e-4"] = peer[-1]["seconds"] / hit[1]
                rep.row(
                    f"convergence {var}: time to 1e-4",
                    f"redres {hit[1]:.3f} s (N = {hit[0]}), Opti peer {peer[-1]['seconds']:.2f} s "
                    f"(N = {peer[-1]['N']}): {entry['peer_over_redres_to_1e-4']:.1f}x",
                )
        elif hit is not None:
            rep.row(f"convergence {var}: time to 1e-4", f"redres {hit[1]:.3f} s (N = {hit[0]})")
        rep.data["convergence"][var] = entry
