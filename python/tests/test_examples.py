"""The examples run, and the README's Python blocks are excerpts of them:
each ```python block of README.md equals a ``# --- README: NAME ---``
section of a script in ``examples/python/``, so no snippet uses a name it
never defines or an API that changed."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = sorted((ROOT / "examples" / "python").glob("*.py")) + [ROOT / "examples" / "quickstart.py"]


def sections() -> dict[str, str]:
    out = {}
    for f in SCRIPTS:
        for m in re.finditer(r"# --- README: (\w+) ---\n(.*?)# --- end ---\n", f.read_text(), re.S):
            out[f"{f.name}:{m.group(1)}"] = m.group(2)
    return out


def test_every_readme_python_block_is_an_example_excerpt() -> None:
    blocks = re.findall(r"```python\n(.*?)```\n", (ROOT / "README.md").read_text(), re.S)
    assert blocks, "README.md has Python blocks"
    known = set(sections().values())
    for b in blocks:
        assert b in known, f"README block not found in examples/python/*.py sections:\n{b}"


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_example_runs(script: Path) -> None:
    r = subprocess.run([sys.executable, script], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, f"{script}:\n{r.stdout}\n{r.stderr}"
    assert r.stdout.strip(), "an example prints what it found"
