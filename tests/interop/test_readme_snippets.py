"""The README's "Use it from your library" snippets run as written (each in a fresh interpreter)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from interop_helpers import INSTALL_HINT

ROOT = Path(__file__).resolve().parents[2]
SECTION = "## Use it from your library"


def readme_snippets() -> list[str]:
    text = (ROOT / "README.md").read_text()
    start = text.index(SECTION)
    end = text.index("\n## ", start + len(SECTION))
    return re.findall(r"```python\n(.*?)```", text[start:end], flags=re.S)


def test_the_section_has_one_snippet_per_library():
    snippets = readme_snippets()
    assert len(snippets) == 3
    for snippet, library in zip(snippets, ("torchrl", "benchmarl", "ray")):
        assert library in snippet


@pytest.mark.parametrize("index, library", [(0, "torchrl"), (1, "benchmarl"), (2, "ray.rllib")])
def test_snippet_runs(index, library, tmp_path):
    pytest.importorskip(library, reason=INSTALL_HINT)
    env = {**os.environ, "MPLBACKEND": "Agg", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
    out = subprocess.run([sys.executable, "-c", readme_snippets()[index]], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip(), "the snippet printed nothing"
