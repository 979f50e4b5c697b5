"""docs/interop.md's cell-action snippets (one per library, moved there from the README) run as written, each in a
fresh interpreter; a library's snippet skips where the library is missing."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from interop_helpers import INSTALL_HINT

ROOT = Path(__file__).resolve().parents[2]
SECTION = '## "Fly to cell" actions'


def doc_snippets() -> list[str]:
    text = (ROOT / "docs" / "interop.md").read_text()
    start = text.index(SECTION)
    end = text.index("\n## ", start + len(SECTION))
    return re.findall(r"```python\n(.*?)```", text[start:end], flags=re.S)


def test_the_section_has_the_pettingzoo_snippet_then_one_per_library():
    snippets = doc_snippets()
    assert len(snippets) == 4
    for snippet, library in zip(snippets, ("uavbench.parallel_env", "torchrl", "benchmarl", "ray")):
        assert library in snippet
    assert all("action_mode=\"cell\"" in s or "\"action_mode\": \"cell\"" in s for s in snippets)


def test_the_pettingzoo_snippet_runs(tmp_path):
    out = subprocess.run([sys.executable, "-c", doc_snippets()[0]], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert float(out.stdout.strip()) > 0


@pytest.mark.parametrize("index, library", [(1, "torchrl"), (2, "benchmarl"), (3, "ray.rllib")])
def test_library_snippet_runs(index, library, tmp_path):
    pytest.importorskip(library, reason=INSTALL_HINT)
    env = {**os.environ, "MPLBACKEND": "Agg", "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0"}
    out = subprocess.run([sys.executable, "-c", doc_snippets()[index]], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.strip(), "the snippet printed nothing"
