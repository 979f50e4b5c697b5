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
    assert registered_source(cellpick.spec) == cellpick.source  # a function of the files: stable


_NORMALIZED: dict[Path, bytes] = {}


def _edited(monkeypatch, code_hash, edited: str) -> dict[str, str]:
    """Every registered agent's fingerprint as if the file `edited` (under uavbench/agents) had changed."""
    from uavbench.agents import agent_spec, list_agents

    real = code_hash.normalized_source

    def fake(path: Path) -> bytes:
        if path not in _NORMALIZED:
            _NORMALIZED[path] = real(path)
        data = _NORMALIZED[path]
        return data + b"an edit" if path.resolve() == (code_hash._AGENTS / edited).resolve() else data

    monkeypatch.setattr(code_hash, "normalized_source", fake)
    code_hash._digest.cache_clear()
    try:
        return {name: registered_source(agent_spec(name)) for name in list_agents()}
    finally:
        monkeypatch.setattr(code_hash, "normalized_source", real)
        code_hash._digest.cache_clear()


def test_editing_one_agent_changes_only_the_run_ids_of_the_agents_its_code_reaches(monkeypatch):
    from uavbench.agents import agent_spec, list_agents
    from uavbench.bench.protocol import code_hash

    before = {name: registered_source(agent_spec(name)) for name in list_agents()}

    def changed(edited: str) -> set[str]:
        after = _edited(monkeypatch, code_hash, edited)
        return {name for name in before if after[name] != before[name]}

    assert changed("references/random_agent.py") == {"random"}
    assert changed("specs/tour.toml") == {"tour"}  # an agent's own spec file: its presets, its limits
    assert changed("native/cell_meta.py") == {"mldrl-cell"}  # the meta-learner, not the other native agents
    sb3 = {"tlppo", "tla2c", "tldqn", "ppo", "a2c", "dqn", "tlppo-shared", "ppo-shared"}
    assert changed("sb3/agent.py") == sb3
    assert changed("configs/dqn.toml") == {"tldqn", "dqn"}
    tour = changed("references/tour.py")  # the tour is code of the agents that plan or explore with it
    assert {"tour", "tour-stale", "tour-replan", "cellpick"} <= tour and not tour & (sb3 | {"random", "mldrl"})
    assert changed("../tasks/tsp.py") == tour  # the OR-Tools glue the tour plans with (in the tasks since issue 23)
    references = {"random", "greedy-max-aoi", "tour", "tour-stale", "tour-replan", "greedy-belief"}
    gae = changed("training/gae.py")  # shared training plumbing: the learners that call it, none of the references
    assert {"cellpick", "mldrl", "mldrl-cell"} <= gae and not gae & (references | sb3)
    assert changed("base.py") == set(before)  # the interface every agent imports
    # an agent that lives in uavbench.interop (the library learners) is followed there too
    assert changed("../interop/benchmarl_agent.py") == {"benchmarl-mappo", "benchmarl-ippo"}


def _rec(run_id: str, created: str, seed: int = 0) -> dict:
    return {"protocol": "p", "agent_ref": "cellpick", "task_id": "uavbench/paper-v0", "split": "test", "index": 0,
            "seed": seed, "tier": "standard", "run_id": run_id, "created_at": created}


def test_the_newest_record_of_a_cell_supersedes_the_others():
    old, new, other = _rec("old", "2026-01-01T00:00:00"), _rec("new", "2026-06-01T00:00:00"), _rec("x", "2025", 1)
    kept, superseded = newest_per_cell([old, other, new])
    assert [r["run_id"] for r in kept] == ["x", "new"]
    assert [r["run_id"] for r in superseded] == ["old"]


def test_a_declared_package_is_hashed_whole_and_its_imports_are_followed(tmp_path: Path, monkeypatch):
    from uavbench.agents import AgentSpec
    from uavbench.bench.protocol import code_hash

    agents = tmp_path / "uavbench" / "agents"
    for name, body in {"alpha/__init__.py": "", "alpha/agent.py": "from ..beta.core import g\n",
                       "alpha/extra.py": "x = 2\n", "beta/__init__.py": "", "beta/core.py": "def g():\n    return 1\n",
                       "beta/other.py": "y = 1\n", "gamma/__init__.py": "x = 1\n"}.items():
        path = agents / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(body)
    monkeypatch.setattr(code_hash, "_AGENTS", agents)
    spec = AgentSpec("alpha", "uavbench.agents.alpha.agent:A")
    owned = {p.relative_to(agents).as_posix() for p in code_hash.agent_files(spec)}
    assert owned == {"alpha/__init__.py", "alpha/agent.py", "beta/__init__.py", "beta/core.py"}  # not other, gamma
    whole = AgentSpec("alpha", "uavbench.agents.alpha.agent:A", code=("uavbench.agents.alpha",))
    assert {p.relative_to(agents).as_posix() for p in code_hash.agent_files(whole)} == owned | {"alpha/extra.py"}
