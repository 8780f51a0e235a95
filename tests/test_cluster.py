"""Stage 2 on a dask cluster whose workers have their own, empty kernel caches: the client's kernels
travel to them (once per worker), every solve there runs compiled, and the best is the serial best."""

from __future__ import annotations

import os

import pytest

import redres as rr
from redres.solvers.kernels import KernelPackage, install_package, package_kernels
from redres.solvers.kernels import build as kernel_build
from redres.solvers.kernels import cache as kernel_cache
from redres.solvers.kernels import ship as kernel_ship

distributed = pytest.importorskip("distributed")
needs_cc = pytest.mark.skipif(kernel_build.find_compiler() is None, reason="no C compiler")


class OwnCache(distributed.WorkerPlugin):
    """Gives every worker a cache folder of its own (as on another host) before it solves anything."""

    def __init__(self, root: str):
        self.root = root

    def setup(self, worker) -> None:
        os.environ["REDRES_CACHE"] = os.path.join(self.root, f"worker-{worker.name}")
        os.environ["REDRES_BACKGROUND_COMPILE"] = "0"  # a worker without the kernels solves interpreted


@needs_cc
@pytest.mark.slow  # a two-process cluster and one compile: ~6 s
def test_the_kernels_travel_to_workers_with_empty_caches(tmp_path, monkeypatch):
    monkeypatch.setenv("REDRES_CACHE", str(tmp_path / "client"))
    pb = rr.examples.paper_problem(False)
    kw = dict(method="grid", grid_points=6, compiled=True, progress=False)
    serial = rr.search_initial_pose(pb, **kw)  # compiles the kernels into the client's cache
    assert all(e.kernels for e in serial.evaluations if e.iterations > 0)
    with (
        distributed.LocalCluster(
            n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
        ) as lc,
        distributed.Client(lc) as client,
    ):
        client.register_plugin(OwnCache(str(tmp_path)))
        res = rr.search_initial_pose(pb, **kw, executor=client.get_executor())
    assert res.best.cost == pytest.approx(serial.best.cost, rel=1e-9)
    assert len(res.workers) == 2 and sum(w["solves"] for w in res.workers.values()) == res.n_computed
    for name, w in res.workers.items():
        assert w["compiled"] == w["solves"] > 0 and w["interpreted"] == 0, (name, w)
        assert w["kernels"][0].startswith("received from the client"), (name, w)
    for i in range(2):  # each worker's own folder holds the entry it received
        assert len(list((tmp_path / f"worker-{i}").glob("*.so"))) == 1
    assert all(e.worker and e.task_time > 0 for e in res.evaluations if e.iterations > 0)


@needs_cc
def test_a_package_with_a_wrong_sha256_is_not_installed(tmp_path, monkeypatch):
    monkeypatch.setenv("REDRES_CACHE", str(tmp_path / "client"))
    monkeypatch.setattr(kernel_build, "FLAGS", ("-O0", "-fPIC", "-shared"))
    pb = rr.examples.paper_problem(False)
    assert rr.compile_kernels(pb) is not None
    package = package_kernels(pb)
    assert set(package.files) == {"so", "model"} and package.size > 1e5
    monkeypatch.setenv("REDRES_CACHE", str(tmp_path / "worker"))
    monkeypatch.setattr(kernel_cache, "_loaded", {})
    so = package.files["so"]
    bad = KernelPackage(package.key, package.meta, package.files | {"so": so[:-1] + bytes([so[-1] ^ 1])})
    assert install_package(bad).startswith("not installed: the so file arrived with another sha256")
    assert not (tmp_path / "worker").exists()
    monkeypatch.setattr(kernel_ship, "_installed", {})
    assert install_package(package).startswith("received from the client")
    assert install_package(package) == install_package(package)  # once per process
    assert kernel_cache.load_kernels(rr.examples.paper_problem(False)) is not None
