"""The house in layers: every module's imports parsed, no cycle (not even through ``TYPE_CHECKING``
imports), no upward import, no private name of another module, in-function imports only for
optional dependencies and the plotting backend, one import path per public name.

Layers, lowest first: base (exceptions and private helpers) → model → results → solvers →
drivers → reports → the package's top (``redres/__init__.py``, the CLI, the ``redres.plot`` alias).
Imports inside ``if TYPE_CHECKING:`` blocks are annotations only: they are left out of the layer
checks, not out of the cycle check.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "redres"
LAYERS = {
    "base": 0,
    "model": 1,
    "results": 2,
    "solvers": 3,
    "drivers": 4,
    "reports": 5,
    "top": 6,
}
BASE = {
    "redres.exceptions",
    "redres._casadi",
    "redres._checks",
    "redres._io",
    "redres._format",
    "redres._interrupts",
    "redres._quiet",
    "redres._lazy",
}
TOP = {"redres", "redres.cli", "redres.__main__", "redres.plot"}
#: Third-party packages a function may import on first use (optional extras, the plotting backend).
OPTIONAL = {"matplotlib", "cma", "tqdm", "dask", "distributed", "trimesh", "scipy", "pinocchio", "coal"}
#: Underscored names that are public API elsewhere (NamedTuple's methods).
PUBLIC_UNDERSCORED = {"_replace", "_asdict", "_fields", "_make"}


def module_name(path: Path) -> str:
    parts = ["redres", *path.relative_to(ROOT).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def layer(module: str) -> int:
    if module in BASE:
        return LAYERS["base"]
    if module in TOP:
        return LAYERS["top"]
    if module == "redres.examples":
        return LAYERS["model"]  # presets: problems built from the model layer only
    return LAYERS[module.split(".")[1]]


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING"
    )


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    pkg = module.split(".") if MODULES[module].name == "__init__.py" else module.split(".")[:-1]
    base = pkg[: len(pkg) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports(module: str, type_checking: bool = False):
    """``(target, names, in_function)`` of every import of ``module`` outside TYPE_CHECKING blocks
    (and inside them too with ``type_checking``)."""
    tree = ast.parse(MODULES[module].read_text())
    out = []

    def visit(node, in_function: bool):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child) and not type_checking:
                continue
            inside = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
            if isinstance(child, ast.Import):
                out.extend((a.name, (), in_function) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                target = _resolve(module, child)
                for a in child.names:
                    sub = f"{target}.{a.name}"
                    out.append((sub, (), in_function) if sub in MODULES else (target, (a.name,), in_function))
            visit(child, inside)

    visit(tree, False)
    return out


def graph(type_checking: bool = False) -> dict[str, set[str]]:
    return {m: {t for t, _, _ in imports(m, type_checking) if t in MODULES and t != m} for m in MODULES}


def cycles(g: dict[str, set[str]]) -> list[str]:
    state, stack, found = {}, [], []

    def dfs(m):
        state[m] = "open"
        stack.append(m)
        for t in sorted(g[m]):
            if state.get(t) == "open":
                found.append(" -> ".join([*stack[stack.index(t) :], t]))
            elif t not in state:
                dfs(t)
        stack.pop()
        state[m] = "done"

    for m in sorted(g):
        if m not in state:
            dfs(m)
    return found


def test_every_module_is_in_a_layer():
    for m in MODULES:
        assert layer(m) in LAYERS.values(), m


def test_no_import_runs_back_up_a_layer():
    upward = [
        f"{m} ({layer(m)}) imports {t} ({layer(t)})"
        for m in MODULES
        for t, _, _ in imports(m)
        if t in MODULES and layer(t) > layer(m)
    ]
    assert not upward, "\n".join(upward)


def test_there_is_no_import_cycle():
    found = cycles(graph())
    assert not found, "\n".join(found)


def test_there_is_no_import_cycle_even_through_type_checking_imports():
    """Where a module needs another's type only, a protocol of what it reads breaks a circle
    (``redres.model.symbolic.protocols``): no circle even counting the ``TYPE_CHECKING`` imports."""
    found = cycles(graph(type_checking=True))
    assert not found, "\n".join(found)


def test_no_private_name_of_another_module_is_used():
    """``from x import _name`` and ``obj._name`` where ``_name`` is not defined in the module itself."""
    bad = []
    for m, path in MODULES.items():
        tree = ast.parse(path.read_text())
        own = {
            n.name
            for n in ast.walk(tree)
            if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
        }
        own |= {
            t.id
            for n in ast.walk(tree)
            if isinstance(n, ast.Assign)
            for t in n.targets
            if isinstance(t, ast.Name)
        }
        own |= {
            n.target.id
            for n in ast.walk(tree)
            if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
        }
        own |= {
            n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute) and isinstance(n.ctx, ast.Store)
        }
        own |= {
            a.arg for n in ast.walk(tree) if isinstance(n, ast.arguments) for a in (*n.args, *n.kwonlyargs)
        }
        for t, names, _ in imports(m):
            bad += [
                f"{m}: from {t} import {n}" for n in names if n.startswith("_") and not n.startswith("__")
            ]
        for n in ast.walk(tree):
            if (
                isinstance(n, ast.Attribute)
                and n.attr.startswith("_")
                and not n.attr.startswith("__")
                and n.attr not in own | PUBLIC_UNDERSCORED
                and not (isinstance(n.value, ast.Name) and n.value.id in ("self", "cls"))
            ):
                bad.append(f"{m}:{n.lineno}: .{n.attr}")
    assert not bad, "\n".join(bad)


def test_in_function_imports_are_optional_dependencies_or_the_plotting_backend():
    bad = []
    for m in MODULES:
        for t, _, in_function in imports(m):
            if not in_function:
                continue
            top = t.split(".")[0]
            if t == "redres.reports.plot" or top in OPTIONAL:
                continue
            bad.append(f"{m}: imports {t} inside a function")
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("module", sorted(set(MODULES) - {"redres.__main__"}))  # that one runs the CLI
def test_every_module_imports(module):
    __import__(module)


# -- one import path per public name ---------------------------------------------------------------
def defined(module: str) -> set[str]:
    """The names a module binds itself at its top level (functions, classes, assignments), not the
    ones it imports."""
    out: set[str] = set()

    def visit(body):
        for n in body:
            if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                out.add(n.name)
            elif isinstance(n, ast.Assign):
                out.update(x.id for t in n.targets for x in ast.walk(t) if isinstance(x, ast.Name))
            elif isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name):
                out.add(n.target.id)
            elif isinstance(n, ast.If | ast.Try):
                visit(n.body)
                visit(n.orelse)

    visit(ast.parse(MODULES[module].read_text()).body)
    return out


def exported(module: str) -> list[str]:
    """``__all__`` of a module (empty without one)."""
    for n in ast.parse(MODULES[module].read_text()).body:
        if isinstance(n, ast.Assign) and any(
            isinstance(t, ast.Name) and t.id == "__all__" for t in n.targets
        ):
            return [e.value for e in n.value.elts]
    return []


def is_package(module: str) -> bool:
    return MODULES[module].name == "__init__.py"


def inside(package: str) -> list[str]:
    """The modules inside a package, at any depth."""
    return [m for m in MODULES if m.startswith(package + ".")]


def may_provide(module: str, name: str) -> bool:
    """Whether ``name`` may be imported from ``module``: a submodule of it; a name the module
    defines; for a package, a name that a module inside it defines (a package's ``__init__``
    re-exports the names of its own modules); anything for ``redres`` itself (the public API)."""
    if f"{module}.{name}" in MODULES or name in defined(module) or module == "redres":
        return True
    return is_package(module) and any(name in defined(c) for c in inside(module))


def test_a_module_lists_in_its___all___only_what_it_may_provide():
    """No module other than a package's ``__init__`` re-exports another module's name: a module's
    ``__all__`` holds the names it defines; a package's the names defined inside it."""
    bad = [
        f"{m}: __all__ lists {name!r}, defined elsewhere"
        for m in MODULES
        for name in exported(m)
        if not may_provide(m, name)
    ]
    assert not bad, "\n".join(bad)


# -- the registries the drivers trust (issue 28) -------------------------------------------------
def _docstrings(tree: ast.Module) -> set[int]:
    """The ids of the constant nodes that are docstrings (of the module, a class or a function)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def _solver_names_in(m: str, source: str, names) -> list[str]:
    """The string literals of ``source`` (docstrings aside) that are, or quote, one of ``names``."""
    tree = ast.parse(source)
    docs = _docstrings(tree)
    quoted = [f"'{n}'" for n in names] + [f'"{n}"' for n in names]
    return [
        f"{m}:{node.lineno}: {node.value!r}"
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and id(node) not in docs
        and (node.value in names or any(q in node.value for q in quoted))
    ]


def test_no_driver_module_names_a_registered_solver():
    """The drivers ask a solver's spec what it can do: no string literal outside a docstring is a
    registered solver's name ("direct", "indirect"), quoted in a message either."""
    import redres.solvers

    names = redres.solvers.solver_names()
    assert {"direct", "indirect"} <= set(names)
    bad = [
        line
        for m, path in MODULES.items()
        if m.startswith("redres.drivers")
        for line in _solver_names_in(m, path.read_text(), names)
    ]
    assert not bad, "\n".join(bad)


def test_every_name_is_imported_from_its_module_or_its_package():
    """Every ``from x import name`` in redres (``TYPE_CHECKING`` and in-function imports too) and
    every ``module.name`` of an imported redres module names a module that may provide it: where
    the name is defined, or the package of that module (or ``redres``)."""
    bad = []
    for m in MODULES:
        bad += [
            f"{m}: from {t} import {n}"
            for t, names, _ in imports(m, type_checking=True)
            if t in MODULES
            for n in names
            if n != "*" and not may_provide(t, n)
        ]
        tree = ast.parse(MODULES[m].read_text())
        aliases = {}  # local name -> the redres module it is bound to
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                target = _resolve(m, node)
                aliases.update({a.asname or a.name: f"{target}.{a.name}" for a in node.names})
            elif isinstance(node, ast.Import):
                aliases.update({a.asname: a.name for a in node.names if a.asname})
        aliases = {k: v for k, v in aliases.items() if v in MODULES}
        bad += [
            f"{m}:{node.lineno}: {node.value.id}.{node.attr} ({aliases[node.value.id]})"
            for node in ast.walk(tree)
            if isinstance(node, ast.Attribute)
            and isinstance(node.value, ast.Name)
            and node.value.id in aliases
            and not node.attr.startswith("__")
            and not may_provide(aliases[node.value.id], node.attr)
        ]
    assert not bad, "\n".join(bad)


#: Methods that change a container or an object in place.
MUTATORS = {"append", "extend", "insert", "add", "update", "setdefault", "register", "__setitem__"}


def _module_level(tree: ast.Module):
    """The statements that run when the module is imported (function and class bodies left out,
    ``if``/``try``/``with`` blocks at module level included)."""
    todo = list(tree.body)
    while todo:
        node = todo.pop(0)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            continue
        if isinstance(node, ast.If | ast.Try | ast.With | ast.For):
            if isinstance(node, ast.If) and _is_type_checking(node):
                continue
            todo += [*node.body, *getattr(node, "orelse", []), *getattr(node, "finalbody", [])]
            todo += [s for h in getattr(node, "handlers", []) for s in h.body]
            continue
        yield node


def _root(node):
    while isinstance(node, ast.Attribute | ast.Subscript | ast.Call):
        node = node.func if isinstance(node, ast.Call) else node.value
    return node.id if isinstance(node, ast.Name) else None


def _registrations(m: str, tree: ast.Module) -> list[str]:
    """What module ``m`` does on import to another layer's objects: calls of an imported
    ``register*`` function, mutating methods, item or attribute assignments, ``setattr``."""
    foreign: dict[str, str] = {}  # a name bound by a module-level import -> its module
    for node in _module_level(tree):
        if isinstance(node, ast.ImportFrom):
            target = _resolve(m, node)
            for a in node.names:
                sub = f"{target}.{a.name}"
                foreign[a.asname or a.name] = sub if sub in MODULES else target
        elif isinstance(node, ast.Import):
            for a in node.names:
                foreign[a.asname or a.name.split(".")[0]] = a.name
    other = {n: src for n, src in foreign.items() if src in MODULES and layer(src) != layer(m)}
    bad = []
    for node in _module_level(tree):
        for sub in ast.walk(node):
            if isinstance(sub, ast.Call):
                f = sub.func
                if isinstance(f, ast.Name) and f.id in other and f.id.startswith("register"):
                    bad.append(f"{m}:{sub.lineno}: calls {other[f.id]}.{f.id} on import")
                if isinstance(f, ast.Attribute) and f.attr in MUTATORS and _root(f.value) in other:
                    bad.append(f"{m}:{sub.lineno}: {ast.unparse(f)}(...) on import")
                if isinstance(f, ast.Name) and f.id == "setattr" and sub.args and _root(sub.args[0]) in other:
                    bad.append(f"{m}:{sub.lineno}: setattr on {ast.unparse(sub.args[0])} on import")
            if isinstance(sub, ast.Assign):
                targets = sub.targets
            elif isinstance(sub, ast.AugAssign | ast.AnnAssign):
                targets = [sub.target]
            else:
                targets = []
            for t in targets:
                if isinstance(t, ast.Attribute | ast.Subscript) and _root(t) in other:
                    bad.append(f"{m}:{sub.lineno}: assigns {ast.unparse(t)} on import")
    return bad


def test_no_import_time_registration_across_layers():
    """Importing a module never registers into, or appends to, a global of another layer (as the
    kernel cache of 0.4 appended to the model layer's MODEL_SOURCES, which changed what
    ``Problem.model`` did): registration within a layer (a solver into the solvers' registry)
    is the registry's business."""
    bad = [line for m, path in MODULES.items() for line in _registrations(m, ast.parse(path.read_text()))]
    assert not bad, "\n".join(bad)


def test_the_registration_checks_find_what_they_forbid():
    """The checks above on the code of 0.4 they were written against."""
    cache = "from ..model.symbolic.model import MODEL_SOURCES, Model\n\nMODEL_SOURCES.append(len)\n"
    assert _registrations("redres.solvers.registry", ast.parse(cache)) == [
        "redres.solvers.registry:3: MODEL_SOURCES.append(...) on import"
    ]
    same_layer = "from .kernels import note\nnote.update({})\n"  # within the solvers layer: allowed
    assert _registrations("redres.solvers.registry", ast.parse(same_layer)) == []
    feasible = (
        'def f(spec):\n    """Direct or "indirect"."""\n    return spec.name in ("direct", "indirect")\n'
    )
    assert len(_solver_names_in("redres.drivers.feasible", feasible, ("direct", "indirect"))) == 2
    message = "raise ValueError(\"use solver='direct'\")\n"
    assert _solver_names_in("redres.drivers.x", message, ("direct",))
