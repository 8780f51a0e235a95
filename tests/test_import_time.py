"""What ``import redres`` imports (issue 31), checked by structure, never by a timing.

``import redres`` imports the package, its exceptions and :mod:`redres._lazy`; every other name
loads on first use (PEP 562). Each lazy package says where its names live twice, for Python
(``_LAZY``, ``_SUBMODULES``) and for the type checkers (its ``TYPE_CHECKING`` imports): both
must agree, and every name must resolve to the object its module defines.
"""

from __future__ import annotations

import ast
import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "redres"
#: Optional or heavy third-party packages that ``import redres`` never imports.
HEAVY = ("matplotlib", "trimesh", "pinocchio", "dask", "distributed", "scipy", "cma", "tqdm", "pandas")
#: Standard-library modules that only some paths need (the URDF reader, files, subprocesses).
STDLIB_LATER = ("xml", "zipfile", "subprocess", "multiprocessing", "importlib.metadata", "email", "csv")


def _new_modules(code: str) -> list[str]:
    """The modules that ``code`` imports in a fresh process, beyond casadi and numpy."""
    probe = (
        "import sys, casadi, numpy; before = set(sys.modules); "
        f"{code}; import json; print(json.dumps(sorted(set(sys.modules) - before)))"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def _lazy_packages() -> list[str]:
    out = []
    for path in sorted(ROOT.rglob("__init__.py")):
        if "_LAZY" in path.read_text():
            parts = ["redres", *path.parent.relative_to(ROOT).parts]
            out.append(".".join(parts))
    return out


def test_import_redres_imports_only_the_package():
    new = _new_modules("import redres")
    assert [m for m in new if m.startswith("redres")] == ["redres", "redres._lazy", "redres.exceptions"]
    assert not [m for m in new if m.split(".")[0] in HEAVY]
    assert not [m for m in new if any(m == s or m.startswith(s + ".") for s in STDLIB_LATER)]


def test_a_problem_and_its_solve_import_no_driver_report_or_optional_package():
    """The paper's problem built and solved (a short one): no stage 2, no reports, no URDF reader,
    no plotting, no optional extra."""
    new = _new_modules(
        "import redres as rr; p = rr.examples.paper_problem(N=10); "
        "s = rr.solve_direct(p, max_iter=3, compiled=False); s.verdict"
    )
    assert not [m for m in new if m.split(".")[0] in HEAVY]
    for module in ("redres.drivers", "redres.reports", "redres.model.robots.urdf.reader"):
        assert module not in new, module
    assert "xml.etree.ElementTree" not in new


def test_the_registry_finds_the_built_in_solvers_on_its_own():
    """A lazily imported solver is registered when the registry is first asked."""
    new = _new_modules(
        "from redres.solvers.registry import get_solver, solver_names; "
        "assert solver_names()[:2] == ('direct', 'indirect'), solver_names(); get_solver('indirect')"
    )
    assert "redres.solvers.direct.solve" in new


def _type_checking_names(package: str) -> tuple[dict[str, str], set[str]]:
    """``(name -> relative module, submodules)`` of the ``TYPE_CHECKING`` imports of a package."""
    path = ROOT.joinpath(*package.split(".")[1:], "__init__.py")
    names: dict[str, str] = {}
    subs: set[str] = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.If) and getattr(node.test, "id", None) == "TYPE_CHECKING":
            for imp in node.body:
                assert isinstance(imp, ast.ImportFrom) and imp.level == 1, ast.unparse(imp)
                for alias in imp.names:
                    if imp.module is None:
                        subs.add(alias.name)
                    else:
                        names[alias.name] = "." + imp.module
    return names, subs


@pytest.mark.parametrize("package", _lazy_packages())
def test_a_lazy_package_says_the_same_to_python_and_to_type_checkers(package):
    module = importlib.import_module(package)
    lazy, subs = vars(module)["_LAZY"], set(vars(module)["_SUBMODULES"])
    names, typed_subs = _type_checking_names(package)
    assert lazy == names
    assert typed_subs <= subs
    folder = ROOT.joinpath(*package.split(".")[1:])
    on_disk = {p.stem for p in folder.glob("*.py") if p.stem not in ("__init__", "__main__")}
    on_disk |= {p.name for p in folder.iterdir() if (p / "__init__.py").exists()}
    assert subs <= on_disk
    assert {s for s in on_disk if not s.startswith("_")} <= subs | ({"cli"} if package == "redres" else set())
    assert set(module.__all__) <= set(lazy) | set(vars(module)) | subs
    assert set(module.__all__) <= set(dir(module))
    for name, where in lazy.items():
        assert getattr(module, name) is getattr(importlib.import_module(where, package), name), name
