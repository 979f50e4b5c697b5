"""The README is the front door: its set-up commands exist, its quick start runs as written, its headline table is
the one of docs/results.md, and every local link of the README and of docs/ leads to a file (and heading) that exists."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md")), ROOT / "benchmarks" / "README.md"]


def _section(text: str, heading: str) -> str:
    start = text.index(heading)
    end = text.find("\n## ", start + len(heading))
    return text[start:] if end < 0 else text[start:end]


def _without_code(text: str) -> str:
    return re.sub(r"```.*?```", "", text, flags=re.S)


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_the_two_set_up_commands_are_there_and_ci_runs_the_test_one():
    setup = _section(README.read_text(), "## Set-up: two commands")
    assert "bash scripts/bench.sh" in setup and "bash scripts/test.sh" in setup
    assert (ROOT / "scripts" / "bench.sh").is_file() and (ROOT / "scripts" / "test.sh").is_file()
    assert "bash scripts/test.sh" in (ROOT / ".ci" / "run").read_text()


def test_the_headline_table_is_the_one_of_the_results_page():
    table = re.findall(r"^\|.*\|$", _section(README.read_text(), "## Headline"), flags=re.M)
    assert len(table) > 5 and table[0].startswith("| agent | J |")
    assert "\n".join(table) in (ROOT / "docs" / "results.md").read_text()


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_local_link_resolves(page):
    broken = []
    for target in re.findall(r"\]\(([^)\s]+)\)", _without_code(page.read_text())):
        if re.match(r"[a-z]+:", target):
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path) if path else page
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md":
            headings = re.findall(r"^#+ (.*)$", _without_code(dest.read_text()), flags=re.M)
            if anchor not in {_slug(h) for h in headings}:
                broken.append(target)
    assert not broken, f"{page.name}: {broken}"


def test_the_quick_start_runs_as_written(tmp_path):
    snippets = re.findall(r"```python\n(.*?)```", _section(README.read_text(), "## Quick start"), flags=re.S)
    assert len(snippets) == 1 and "uavbench.parallel_env" in snippets[0]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "-c", snippets[0]], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "'J'" in out.stdout and (tmp_path / "trajectory.png").is_file()
