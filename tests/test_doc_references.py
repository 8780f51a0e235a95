"""Every ``redres.x.y`` that the README, the CHANGELOG, the notebooks and the docstrings and
comments of the package name resolves: the longest importable module prefix, then attributes."""

from __future__ import annotations

import importlib
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: a quoted "redres.x" is a value (a file's kind), not a reference
NAME = re.compile(r"(?<![\w.\"'])redres(?:\.[A-Za-z_]\w*)+")


def _texts() -> dict[str, str]:
    out = {
        p.name: p.read_text() for p in (ROOT / "README.md", ROOT / "CHANGELOG.md", ROOT / "EXPERT_NOTES.md")
    }
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(nb.read_text())["cells"]
        out[nb.name] = "\n".join("".join(c["source"]) for c in cells)
    for py in sorted((ROOT / "redres").rglob("*.py")):
        out[str(py.relative_to(ROOT))] = py.read_text()
    return out


def references() -> list[tuple[str, str]]:
    """``(where, name)`` of every distinct dotted name, first place it is named."""
    seen: dict[str, str] = {}
    for where, text in _texts().items():
        for name in NAME.findall(text):
            seen.setdefault(name.rstrip("."), where)
    return sorted((w, n) for n, w in seen.items())


def resolves(name: str) -> bool:
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            if hasattr(obj, attr):
                obj = getattr(obj, attr)
            elif isinstance(obj, type) and attr in getattr(obj, "__annotations__", {}):
                obj = None  # a field without a default (a dataclass's): nothing further to resolve
            else:
                return False
        return True
    return False


def test_there_are_references_to_check():
    assert len(references()) > 20


@pytest.mark.parametrize(("where", "name"), references())
def test_a_named_module_or_attribute_imports(where, name):
    assert resolves(name), f"{where} names {name}, which does not import"


def test_the_readme_layout_names_every_module():
    """The README's Layout table names every module and package of redres (by its last name)."""
    text = (ROOT / "README.md").read_text()
    layout = text[text.index("## Layout") :]
    layout = layout[: layout.find("\n## ", 4) % (len(layout) + 1)]  # to the next section or the end
    named = {part for token in re.findall(r"`([\w/]+)`", layout) for part in token.split("/")}
    missing = sorted(
        str(p.relative_to(ROOT))
        for p in (ROOT / "redres").rglob("*.py")
        if p.stem not in {"__init__", "__main__"} and p.stem not in named
    ) + sorted(
        str(p.relative_to(ROOT))
        for p in (ROOT / "redres").rglob("__init__.py")
        if p.parent != ROOT / "redres" and p.parent.name not in named
    )
    assert not missing, f"README's Layout omits {missing}"
