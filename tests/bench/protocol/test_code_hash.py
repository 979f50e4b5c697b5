"""Resume keys on the agent's code: docstring edits keep a registered agent's fingerprint, code edits change it;
a leaderboard keeps only the newest record of a cell."""

from __future__ import annotations

from pathlib import Path

from uavbench.bench.protocol.code_hash import normalized_source, registered_source
from uavbench.bench.report.sources import newest_per_cell
from uavbench.bench.protocol.loading import load_agent


def test_docstrings_and_comments_do_not_count_code_does(tmp_path: Path):
    a, b, c = tmp_path / "a.py", tmp_path / "b.py", tmp_path / "c.py"
    a.write_text('"""Module doc."""\n\ndef f(x):\n    """Doc."""\n    return x + 1  # a comment\n')
    b.write_text('"""Another doc."""\n\ndef f(x):\n    """Changed doc."""\n    # another comment\n    return x + 1\n')
    c.write_text('"""Module doc."""\n\ndef f(x):\n    """Doc."""\n    return x + 2\n')
    assert normalized_source(a) == normalized_source(b)
    assert normalized_source(a) != normalized_source(c)


def test_registered_agents_carry_a_code_fingerprint():
    tour, cellpick = load_agent("tour"), load_agent("cellpick")
    assert tour.source.startswith("code:") and cellpick.source.startswith("code:")
    assert tour.source != cellpick.source  # the native package is part of cellpick's code, not the tour's
    assert registered_source(cellpick.factory) == cellpick.source  # a function of the files: stable


def _rec(run_id: str, created: str, seed: int = 0) -> dict:
    return {"protocol": "p", "agent_ref": "cellpick", "task_id": "uavbench/paper-v0", "split": "test", "index": 0,
            "seed": seed, "tier": "standard", "run_id": run_id, "created_at": created}


def test_the_newest_record_of_a_cell_supersedes_the_others():
    old, new, other = _rec("old", "2026-01-01T00:00:00"), _rec("new", "2026-06-01T00:00:00"), _rec("x", "2025", 1)
    kept, superseded = newest_per_cell([old, other, new])
    assert [r["run_id"] for r in kept] == ["x", "new"]
    assert [r["run_id"] for r in superseded] == ["old"]


def test_an_agent_package_that_imports_another_hashes_it_too(tmp_path: Path, monkeypatch):
    from uavbench.bench.protocol import code_hash

    agents = tmp_path / "uavbench" / "agents"
    for name, body in {"alpha/__init__.py": "from ..beta.core import g\n", "beta/__init__.py": "",
                       "beta/core.py": "def g():\n    return 1\n", "gamma/__init__.py": "x = 1\n"}.items():
        path = agents / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(body)
    monkeypatch.setattr(code_hash, "_AGENTS", agents)
    owned = {p.relative_to(agents).as_posix() for p in code_hash._own_files(agents / "alpha" / "__init__.py")}
    assert owned == {"alpha/__init__.py", "beta/__init__.py", "beta/core.py"}  # beta followed, gamma not
    assert {p.relative_to(agents).as_posix() for p in code_hash._own_files(agents / "gamma" / "__init__.py")} \
        == {"gamma/__init__.py"}
