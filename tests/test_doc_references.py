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
        try:
            for attr in parts[k:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return False
        return True
    return False


def test_there_are_references_to_check():
    assert len(references()) > 20


@pytest.mark.parametrize(("where", "name"), references())
def test_a_named_module_or_attribute_imports(where, name):
    assert resolves(name), f"{where} names {name}, which does not import"
