import json
import subprocess
import sys

import pytest

import redres as rr

pytestmark = pytest.mark.slow  # stage-2 searches / whole pipelines: the full tier


@pytest.fixture(scope="module")
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    proc = subprocess.run(
        [sys.executable, "-m", "redres", "paper", "--quick", "--no-progress", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return out, proc.stdout


def test_paper_quick_writes_the_figures_and_the_summary(paper_run):
    out, stdout = paper_run
    assert "stage 2 grid" in stdout and "indirect paper" in stdout
    summary = json.loads((out / "summary.json").read_text())
    for variant in ("unconstrained", "constrained"):
        v = summary["variants"][variant]
        for fig in v["figures"]:
            assert (out / fig).stat().st_size > 10_000, fig
        assert {"grid", "ep"} <= set(v["search"])
    assert (out / "fig1_unconstrained.png").exists() and (out / "fig2_constrained.png").exists()


def test_paper_ends_with_the_feasible_answer(paper_run):
    """The table's last row and summary.json's "answer": the best stage-2 motion by the verdict,
    feasible, from which Fig. 2 is drawn; checked again from its θ(0) by a fresh solve."""
    out, stdout = paper_run
    rows = [line for line in stdout.splitlines() if line.startswith("constrained")]
    assert rows[-1].split()[1] == "answer" and rows[-1].rstrip().endswith("feasible")
    answer = json.loads((out / "summary.json").read_text())["variants"]["constrained"]["answer"]
    assert answer["feasible"] and answer["from"] in ("stage2_grid", "stage2_ep")
    assert (
        "fig2_constrained.png"
        in json.loads((out / "summary.json").read_text())["variants"]["constrained"]["figures"]
    )
    pb = rr.examples.paper_problem(True, N=50)
    again = rr.solve_feasible(pb, theta0=answer["theta0"])
    assert again.feasible and again.extras["cost_at_start_weights"] == pytest.approx(answer["cost"], rel=1e-3)


@pytest.mark.parametrize("constrained", [False, True])
def test_paper_summary_costs_match_solve_direct(paper_run, constrained):
    out, _ = paper_run
    summary = json.loads((out / "summary.json").read_text())
    v = summary["variants"]["constrained" if constrained else "unconstrained"]
    direct = rr.solve_direct(rr.examples.paper_problem(constrained, N=summary["N"]))
    assert v["solutions"]["direct"]["cost"] == pytest.approx(direct.cost, rel=1e-9)
    assert v["solutions"]["indirect_lbfgs"]["cost"] == pytest.approx(direct.cost, rel=1e-3)
    assert v["search"]["grid"]["best_cost"] <= direct.cost


def test_bench_quick_runs_and_writes_json(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, "-m", "redres", "bench", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.read_text())
    assert data["paper"]["constrained"]["direct_penalty"]["status"] == "converged"
    assert data["scaling_N_exponent"] > 0 and len(data["scaling_n"]) == 2
    assert "fitted exponent" in proc.stdout
    backends = data["backends"]["paper_problem()"]
    assert backends["fatrop"]["cost"] == pytest.approx(backends["ipopt, interpreted"]["cost"], rel=1e-9)
