"""`load_agent`: registered names, file and module references, entry points (protocol/loading.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavbench.agents import Agent
from uavbench.bench import load_agent

AGENTS = Path(__file__).resolve().parents[1] / "engine_agents" / "bad_agents.py"


def test_load_agent_registered_name():
    f = load_agent("random")
    assert f.kind == "registered" and f.source.startswith("code:") and f.name == "random" and f.privileged is False
    assert isinstance(f.make(seed=3, tier="smoke"), Agent)


def test_load_agent_file_reference():
    f = load_agent(f"{AGENTS}:NamedAgent")
    assert f.kind == "file" and f.source.startswith("sha256:") and f.name == "named-test-agent"
    assert isinstance(f(), Agent)
    assert load_agent(f.load_ref).factory is f.factory  # loads the same module once
    with pytest.raises(ValueError, match="has no attribute 'NamedAgnet'"):
        load_agent(f"{AGENTS}:NamedAgnet")
    with pytest.raises(ValueError, match="does not exist"):
        load_agent("no/such/file.py:X")


def test_load_agent_module_reference():
    f = load_agent("uavbench.agents.references.greedy:GreedyMaxAoIAgent")
    assert f.kind == "module" and f.privileged is True and f.name == "greedy-max-aoi"
    with pytest.raises(ValueError, match="no module named"):
        load_agent("uavbench.nosuch:Agent")


def test_load_agent_entry_point(tmp_path, monkeypatch):
    dist = tmp_path / "uavbench_test_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: uavbench-test-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[uavbench.agents]\nplugin-tour = uavbench.agents.references.tour:TourAgent\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    f = load_agent("plugin-tour")
    assert f.kind == "entry_point" and f.source == "uavbench-test-plugin==0.1" and f.privileged is True
    with pytest.raises(ValueError, match="did you mean 'plugin-tour'"):
        load_agent("plugin-tuor")


def test_an_entry_point_may_publish_an_agent_spec(tmp_path, monkeypatch):
    dist = tmp_path / "uavbench_spec_plugin-0.2.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: uavbench-spec-plugin\nVersion: 0.2\n")
    (dist / "entry_points.txt").write_text("[uavbench.agents]\nspec-random = spec_plugin:SPEC\n")
    (tmp_path / "spec_plugin.py").write_text(
        "from uavbench.agents import AgentSpec\n"
        "SPEC = AgentSpec(name='spec-random', path='uavbench.agents.references.random_agent:RandomAgent', max_uavs=2,\n"
        "                 training_note='none at all', presets={'smoke': {}})\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    f = load_agent("spec-random")
    assert (f.kind, f.name, f.max_uavs, f.training_note, f.source) == ("entry_point", "spec-random", 2, "none at all",
                                                                      "uavbench-spec-plugin==0.2")
    assert type(f.make(seed=0, tier="smoke")).__name__ == "RandomAgent"
    with pytest.raises(ValueError, match="unknown tier 'quick' for agent 'spec-random'"):
        f.make(seed=0, tier="quick")


def test_load_agent_rejects_non_agents():
    f = load_agent("uavbench.tasks:make_task")
    with pytest.raises(TypeError):
        f()
