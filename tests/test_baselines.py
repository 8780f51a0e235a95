import numpy as np
import pytest

import redres as rr
from redres.solvers.baselines import local_motion


def test_local_baselines_drift_while_the_global_optimum_is_periodic(paper_con, direct_con):
    pinv = local_motion(paper_con, "pseudoinverse", cycles=5)
    gp = local_motion(paper_con, "gradient_projection", cycles=5)
    print(
        f"drift after one cycle: pseudoinverse {pinv.drift[0]:.4f} rad, gradient projection "
        f"{gp.drift[0]:.4f} rad, periodic optimum {direct_con.periodicity_error:.2e} rad"
    )
    assert pinv.drift[0] > 1e-3 and gp.drift[0] > 1e-3
    assert direct_con.periodicity_error < 1e-2
    # the local motions cost more and break the limits, worse every cycle
    assert pinv.cost[0] > 10 * direct_con.cost and np.all(np.diff(pinv.cost) > 0)
    assert (
        max(pinv.violations[-1].values())
        > max(pinv.violations[0].values())
        > max(direct_con.violations().values())
    )
    # the first pseudoinverse cycle is exactly solve-free stage 1 with u = 0
    q0 = paper_con.model.cost(paper_con.theta0, np.zeros((paper_con.N + 1, 1)))[0]
    assert pinv.cost[0] == pytest.approx(q0, rel=1e-12)
    assert pinv.theta.shape == (5 * paper_con.N + 1, 3)


def test_bad_baseline_options(paper_free):
    with pytest.raises(rr.InvalidOptionError, match="unknown method"):
        local_motion(paper_free, "jacobian_transpose")
    with pytest.raises(rr.InvalidOptionError, match="cycles"):
        local_motion(paper_free, cycles=0)
