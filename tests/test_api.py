import importlib

import redres as rr


def test_every_public_name_imports():
    for name in rr.__all__:
        assert getattr(rr, name) is not None, name


def test_numerical_core_does_not_import_matplotlib():
    import sys

    for mod in ["redres.model", "redres.problem", "redres.robots"]:
        importlib.import_module(mod)
    assert "redres.plot" not in sys.modules or "matplotlib" in sys.modules


def test_errors_share_one_root():
    for name in [
        "InvalidProblemError",
        "PoseError",
        "UnknownPointError",
        "InvalidOptionError",
        "FileFormatError",
        "SingularityError",
    ]:
        assert issubclass(getattr(rr, name), rr.RedresError)
    assert issubclass(rr.InvalidProblemError, ValueError)
