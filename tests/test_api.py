"""The public surface: names, errors, imports (each import check in a fresh interpreter)."""

import pkgutil
import subprocess
import sys

import pytest

import redres as rr


def test_every_public_name_imports():
    for name in rr.__all__:
        assert getattr(rr, name) is not None, name


def test_the_work_cell_volumes_are_public():
    from redres.model import world as volumes

    names = ("Capsule", "BallObstacle", "CapsuleObstacle", "HalfSpaceObstacle", "BoxObstacle")
    names += ("SelfCollision",)
    for name in names:
        assert name in rr.__all__ and getattr(rr, name) is getattr(volumes, name)


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)


def test_import_redres_does_not_import_matplotlib():
    out = _run("import sys, redres; print('matplotlib' in sys.modules)")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_the_plot_module_imports_matplotlib():  # the check above can fail: it sees matplotlib
    out = _run("import sys, redres.plot; print('matplotlib' in sys.modules)")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "True"


MODULES = sorted(m.name for m in pkgutil.iter_modules(rr.__path__) if m.name not in ("__main__",))


@pytest.mark.slow
@pytest.mark.parametrize("first", MODULES)
def test_every_module_imports_first(first):
    """No import cycle: each module imports on its own in a fresh interpreter, then all the others."""
    others = ", ".join(repr(f"redres.{m}") for m in MODULES)
    code = f"import importlib; importlib.import_module('redres.{first}')"
    out = _run(code + f"; [importlib.import_module(m) for m in ({others})]")
    assert out.returncode == 0, out.stderr


def test_errors_share_one_root():
    for name in [
        "InvalidProblemError",
        "PoseError",
        "UnknownPointError",
        "InvalidOptionError",
        "FileFormatError",
        "SingularityError",
        "SearchError",
        "MissingDependencyError",
    ]:
        assert issubclass(getattr(rr, name), rr.RedresError)
    assert issubclass(rr.InvalidProblemError, ValueError)
    assert issubclass(rr.MissingDependencyError, ImportError)
    assert "pip install 'redres[search]'" in str(rr.MissingDependencyError("CMA-ES", "cma", "search"))


def test_the_version_has_one_source():
    from importlib.metadata import version

    assert rr.__version__ == version("redres")
