"""The pipeline behind ``redres paper``: the seed paper's example end to end.

Stage 1 from the paper's θ(0) (indirect and direct), stage 2 (grid and EP), without and with the
inequality constraints; a table on stdout, figures and ``summary.json`` in a folder. The figures
use whatever matplotlib backend is configured (the ``redres`` command selects ``Agg``).
"""

from __future__ import annotations

import time
from pathlib import Path

from .. import examples
from .._io import write_json
from ..drivers.feasible import solve_feasible
from ..drivers.stage2.search import search_initial_pose
from ..results.verdict import rank
from ..solvers.direct import solve_direct
from ..solvers.indirect import solve_indirect
from .compare import compare

__all__ = ["run_paper"]


def _say(msg: str) -> None:
    print(msg, flush=True)


def run_paper(out: Path, quick: bool = False, progress: bool | None = None) -> dict:
    """Run the paper's example: stage 1 (indirect and direct) and stage 2, both variants.

    Writes the figures and ``summary.json`` to ``out`` and returns the summary.
    """
    import matplotlib.pyplot as plt

    from . import plot

    out.mkdir(parents=True, exist_ok=True)
    N = 50 if quick else 100
    steps: list = []
    summary: dict = {"quick": quick, "N": N, "variants": {}}

    def save(fig, name):
        path = out / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        return path.name

    for constrained in (False, True):
        name = "constrained" if constrained else "unconstrained"
        prob = examples.paper_problem(constrained, N=N)
        v: dict = {"problem": prob.describe(), "solutions": {}, "search": {}, "figures": []}
        _say(f"== {name} (N = {N}) ==")
        _stage1(prob, name, quick, v, steps, save, plot)
        _stage2(prob, name, quick, progress, v, steps, save, plot)
        if constrained:
            v["answer"] = _answer(v, steps, save, plot)
        summary["variants"][name] = v

    _say("")
    _say(_table(steps))
    write_json(out / "summary.json", summary)
    _say(
        f"\nwrote {out / 'summary.json'} and {sum(len(v['figures']) for v in summary['variants'].values())} "
        f"figures to {out}/"
    )
    return summary


def _stage1(prob, name: str, quick: bool, v: dict, steps: list, save, plot) -> None:
    """Stage 1 from the paper's θ(0): direct, L-BFGS, the paper's descent (and, constrained, the
    continuation), their rows, entries and figures."""
    constrained = name == "constrained"
    t = time.perf_counter()
    direct = solve_direct(prob)
    _say(
        f"  direct (IPOPT)            Q* = {direct.cost:.6f}  {direct.status}, {direct.iterations} it, "
        f"{time.perf_counter() - t:.2f} s"
    )
    lbfgs = solve_indirect(prob, "lbfgs")
    _say(
        f"  indirect L-BFGS           Q* = {lbfgs.cost:.6f}  {lbfgs.status}, {lbfgs.iterations} it, "
        f"{lbfgs.solve_time:.2f} s"
    )
    # the paper's fixed-gain steepest descent: the default gain diverges on the constrained
    # example (see redres.solvers.indirect), 1e-5 is stable there
    gain = 1e-5 if constrained else None
    paper = solve_indirect(prob, "paper", gain=gain, max_iter=(300 if quick else 5000))
    _say(
        f"  indirect paper (eq. 32)   Q* = {paper.cost:.6f}  {paper.status}, {paper.iterations} it, "
        f"{paper.solve_time:.2f} s"
    )
    for key, sol in (("direct", direct), ("indirect_lbfgs", lbfgs), ("indirect_paper", paper)):
        v["solutions"][key] = sol.summary()
        steps.append((name, key, sol))
    if constrained:  # the penalties raised from the paper's θ(0) until the verdict holds (or stalls)
        t = time.perf_counter()
        # no hard-constraint fallback here: from the paper's θ(0) the rate limits cannot be met
        # (stage 2 moves θ(0)); IPOPT would spend a minute establishing that
        cont = solve_feasible(prob, initial_guess=direct, hard=False)
        rounds = cont.extras["continuation"]
        _say(
            f"  direct + continuation     Q* = {cont.extras['cost_at_start_weights']:.6f}  {len(rounds)} "
            f"rounds ({cont.extras['continuation_stop']}), {time.perf_counter() - t:.2f} s, "
            f"{'feasible' if cont.feasible else 'not feasible'}"
        )
        v["solutions"]["direct_continuation"] = cont.summary() | {
            "continuation": rounds,
            "continuation_stop": cont.extras["continuation_stop"],
        }
        steps.append((name, "direct+cont.", cont))
    v["comparison_lbfgs_vs_direct"] = {
        "relative_cost_difference": compare(lbfgs, direct).relative_cost_difference,
        "max_theta_difference": compare(lbfgs, direct).max_theta_difference,
    }
    fig_name = "constrained_paper_theta0.png" if constrained else "fig1_unconstrained.png"
    v["figures"] += [
        save(plot.plot_arm(direct, title=f"paper θ(0), {name}: Q* = {direct.cost:.4f}"), fig_name),
        save(plot.plot_solution(direct), f"{name}_solution.png"),
        save(plot.plot_convergence(paper, lbfgs, reference=direct.cost), f"{name}_convergence.png"),
        save(plot.plot_overlay(paper, direct), f"{name}_indirect_vs_direct.png"),
    ]


def _stage2(prob, name: str, quick: bool, progress, v: dict, steps: list, save, plot) -> None:
    """Stage 2 by the grid and by EP: their rows, entries and (grid) the landscape and best pose."""
    for method, budget in (("grid", 12 if quick else 72), ("ep", 8 if quick else 48)):
        t = time.perf_counter()
        count = {"grid": "grid_points", "ep": "evaluations"}[method]
        res = search_initial_pose(prob, method, options={count: budget}, rng=0, progress=progress)
        dt = time.perf_counter() - t
        _say(
            f"  stage 2 {method:<4}              Q* = {res.best.cost:.6f}  at alpha = {res.alpha[0]:.4f} "
            f"(branch {res.branch:+d}), {res.n_computed} solves, {dt:.1f} s, "
            f"{'feasible' if res.best.feasible else 'not feasible'} ({res.best_origin})"
        )
        v["search"][method] = res.summary() | {"time": dt, "best_verdict": res.best.verdict.summary()}
        steps.append((name, f"stage2_{method}", res.best))
        if method == "grid":
            v["figures"] += [
                save(plot.plot_landscape(res), f"{name}_landscape.png"),
                save(
                    plot.plot_arm(res.best, title=f"best initial pose, {name}: Q* = {res.best.cost:.4f}"),
                    f"{name}_best_pose.png",
                ),
            ]


def _answer(v: dict, steps: list, save, plot) -> dict:
    """The constrained example's answer: the best of the stage-2 results by the verdict (feasible
    first, then Q*), its row closing the table and the paper's Fig. 2 drawn from it."""
    found = [(key, s) for name, key, s in steps if name == "constrained" and key.startswith("stage2_")]
    key, best = min(found, key=lambda ks: rank(ks[1].verdict, ks[1].cost))
    state = "feasible" if best.feasible else "NOT feasible: the least violating motion"
    _say(f"  answer ({key[7:]}'s best)      Q* = {best.cost:.6f}  {state}")
    steps.append(("constrained", "answer", best))
    title = (
        f"{'feasible global optimum' if best.feasible else 'least violating motion'}: Q* = {best.cost:.4f}"
    )
    v["figures"].append(save(plot.plot_arm(best, title=title), "fig2_constrained.png"))
    return {"from": key, "cost": best.cost, "feasible": best.feasible, "theta0": best.theta[0].tolist()} | {
        "verdict": best.verdict.summary()
    }


def _table(steps) -> str:
    """The summary table: cost terms, convergence and the verdict (each failed check's value)."""
    head = (
        f"{'variant':<14}{'solver':<16}{'Q*':>10}{'velocity':>10}{'pose':>8}{'vel.pen':>9}{'state':>9}"
        f"{'period':>9}{'|Δθ| cyc':>10}{'iter':>6}{'time s':>8}  {'conv':<5}{'verdict'}"
    )
    lines = [head, "-" * len(head)]
    for name, key, s in steps:
        c = s.cost_terms
        failed = s.verdict.failed
        verdict = (
            "feasible"
            if not failed
            else "FAILED " + ", ".join(f"{f.name} {f.value:.2g} {_short(f.unit)}" for f in failed)
        )
        lines.append(
            f"{name:<14}{key:<16}{s.cost:>10.5f}{c['velocity']:>10.4f}{c['pose']:>8.4f}"
            f"{c['velocity_limit']:>9.2e}{c['state_penalty']:>9.2e}{c['periodic']:>9.2e}"
            f"{s.periodicity_error:>10.2e}{s.iterations:>6d}{s.solve_time:>8.2f}  "
            f"{'yes' if s.converged else 'no':<5}{verdict}"
        )
    lines.append(
        "verdict: limits, obstacle depth, rates, tracking and the cycle checked at the nodes and between "
        "them (tolerances 1e-3 rad, rad/s, length units); success = converged and feasible"
    )
    for name, key, s in steps:
        if "cost_at_start_weights" in s.extras:
            lines.append(
                f"{key} ({name}): Q* and its terms at the raised weights of its round; at the problem's "
                f"weights Q* = {s.extras['cost_at_start_weights']:.6f}"
            )
    return "\n".join(lines)


def _short(unit: str) -> str:
    return "len" if unit == "length units" else unit
