"""Every Python block of the README runs as written, in a fresh process and an empty folder, and
ends as its prose says (the blocks assert what they show: a feasible motion, a cost)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCK = re.compile(r"^```python\n(.*?)^```", re.S | re.M)


def blocks() -> list[tuple[str, str]]:
    """``(heading, code)`` of each Python block, the heading being the section it is in."""
    text = README.read_text()
    out = []
    for match in BLOCK.finditer(text):
        heading = re.findall(r"^## (.+)$", text[: match.start()], re.M)[-1]
        out.append((heading, match.group(1)))
    return out


def test_the_readme_has_python_blocks():
    assert len(blocks()) >= 5


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    """One kernel cache for the blocks, as a user's (later blocks find what earlier ones compiled)."""
    return tmp_path_factory.mktemp("readme-cache")


@pytest.mark.slow  # each block solves (stage 2, a work cell): 5–60 s
@pytest.mark.parametrize(
    "code", [c for _, c in blocks()], ids=[f"{i}-{h}" for i, (h, _) in enumerate(blocks())]
)
def test_a_readme_block_runs_as_written(code, tmp_path, cache):
    env = os.environ | {"MPLBACKEND": "Agg", "REDRES_CACHE": str(cache)}
    done = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900
    )
    assert done.returncode == 0, f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
