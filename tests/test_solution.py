import json

import numpy as np
import pytest

import redres as rr


def test_save_load_round_trips_exactly(tmp_path, direct_con, paper_con):
    path = direct_con.save(tmp_path / "run.npz")
    back = rr.Solution.load(path, paper_con)
    for k in ["t", "theta", "theta_e", "u"]:
        np.testing.assert_array_equal(getattr(back, k), getattr(direct_con, k))
    assert back.cost == direct_con.cost and back.cost_terms == direct_con.cost_terms
    assert (back.status, back.solver, back.iterations) == (
        direct_con.status,
        direct_con.solver,
        direct_con.iterations,
    )
    assert back.violations() == direct_con.violations()
    assert list(tmp_path.iterdir()) == [path]  # no temporary file left behind


def test_interrupted_save_keeps_the_previous_file(tmp_path, direct_con, monkeypatch):
    path = direct_con.save(tmp_path / "run.npz")
    before = path.read_bytes()

    def boom(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(KeyboardInterrupt):
        direct_con.save(path)
    assert path.read_bytes() == before
    assert list(tmp_path.iterdir()) == [path]


def test_loading_a_foreign_or_newer_file_is_a_clear_error(tmp_path, direct_con):
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(3))
    with pytest.raises(rr.FileFormatError, match="not a redres Solution"):
        rr.Solution.load(other)
    path = direct_con.save(tmp_path / "run.npz")
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    meta = json.loads(str(data["meta"]))
    meta["version"] = 99
    data["meta"] = np.array(json.dumps(meta))
    np.savez(tmp_path / "new.npz", **data)
    with pytest.raises(rr.FileFormatError, match="version 99"):
        rr.Solution.load(tmp_path / "new.npz")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(rr.FileFormatError):
        rr.Solution.load(tmp_path / "junk.npz")


def test_loaded_without_problem_says_what_is_missing(tmp_path, direct_con):
    back = rr.Solution.load(direct_con.save(tmp_path / "a.npz"))
    with pytest.raises(rr.FileFormatError, match="no problem attached"):
        back.violations()


def test_theta_dot_is_the_model_rate(direct_free, paper_free):
    td = direct_free.theta_dot
    assert td.shape == (101, 3)
    J = paper_free.robot.jacobian(direct_free.theta[10])
    np.testing.assert_allclose(J @ td[10], paper_free.task.velocity(direct_free.t[10]), atol=1e-10)
