"""docs/interop.md's cell-action snippets: the library ones are the README's (run there), the first runs here."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

from test_readme_snippets import readme_snippets

ROOT = Path(__file__).resolve().parents[2]


def doc_snippets() -> list[str]:
    text = (ROOT / "docs" / "interop.md").read_text()
    start = text.index('## "Fly to cell" actions')
    end = text.index("\n## ", start + 10)
    return re.findall(r"```python\n(.*?)```", text[start:end], flags=re.S)


def test_the_library_snippets_are_the_readme_s():
    snippets = doc_snippets()
    assert len(snippets) == 4
    assert snippets[1:] == readme_snippets()
    assert all("action_mode=\"cell\"" in s or "\"action_mode\": \"cell\"" in s for s in snippets)


def test_the_pettingzoo_snippet_runs(tmp_path):
    out = subprocess.run([sys.executable, "-c", doc_snippets()[0]], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert float(out.stdout.strip()) > 0
