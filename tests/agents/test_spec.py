"""`AgentSpec`: a new agent is one file plus one spec, through the public API; the built-in specs say what
their classes do; every agent refuses an unknown tier alike."""

from __future__ import annotations

import inspect
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import uavbench.agents as ua
from uavbench.agents.registry import _REGISTRY
from uavbench.agents.spec import SPEC_DIR, read_spec_file

AGENT_FILE = '''
    """A lawnmower: each ready UAV sweeps the grid, `row_moves` moves right or left, then one up."""

    import numpy as np

    from uavbench.agents import Agent


    class Lawnmower(Agent):
        """Sweep the area row by row (not privileged: it reads nothing but its own step count)."""

        def __init__(self, *, row_moves: int = 5) -> None:
            self.row_moves = row_moves

        def reset(self, context) -> None:
            self.steps = np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)

        def act(self, obs, context):
            phase = self.steps % (self.row_moves + 1)
            row = self.steps // (self.row_moves + 1)
            moves = np.where(phase == self.row_moves, 0, np.where(row % 2 == 0, 3, 2))
            self.steps += context.ready
            return moves.astype(np.int64)
'''

SPEC_FILE = '''
    name = "lawnmower"
    path = "lawnmower:Lawnmower"
    description = "Sweep the area row by row"
    max_uavs = 1

    [presets.smoke]
    row_moves = 2

    [presets.quick]
    row_moves = 4
'''


@pytest.fixture()
def lawnmower(tmp_path: Path):
    """The one file and the one spec of a new agent, registered as a user does it."""
    (tmp_path / "lawnmower.py").write_text(textwrap.dedent(AGENT_FILE))
    specs = tmp_path / "specs"
    specs.mkdir()
    (specs / "lawnmower.toml").write_text(textwrap.dedent(SPEC_FILE))
    sys.path.insert(0, str(tmp_path))
    try:
        assert ua.register_spec_files(specs) == ["lawnmower"]
        assert "lawnmower" not in sys.modules  # registering imports nothing
        yield ua.agent_spec("lawnmower")
    finally:
        _REGISTRY.pop("lawnmower", None)
        sys.path.remove(str(tmp_path))
        sys.modules.pop("lawnmower", None)


def test_a_new_agent_is_one_file_plus_one_spec(lawnmower):
    from uavbench.bench.protocol.loading import load_agent
    from uavbench.bench.protocol.planning import not_applicable

    agent = ua.make_agent("lawnmower", tier="quick")
    assert type(agent).__name__ == "Lawnmower" and agent.row_moves == 4  # the quick preset
    assert ua.make_agent("lawnmower", tier="quick", row_moves=7).row_moves == 7  # a keyword beats the preset
    assert ua.make_agent("lawnmower").row_moves == 5  # no tier: the class's defaults
    with pytest.raises(ValueError, match="unknown tier 'standard' for agent 'lawnmower'; its tiers are quick, smoke"):
        ua.make_agent("lawnmower", tier="standard")
    res = ua.evaluate(agent, "uavbench/paper-v0", index=0, episodes=2, seed=0, bound=False)
    assert res.J.shape == (2,) and np.isfinite(res.J).all()
    factory = load_agent("lawnmower")  # what the harness reads: the spec only
    assert (factory.name, factory.max_uavs, factory.privileged, factory.kind) == ("lawnmower", 1, False, "registered")
    assert factory.source.startswith("code:")
    assert factory.make(seed=3, tier="smoke").row_moves == 2  # the harness's tier picks the preset
    assert not_applicable("lawnmower", factory.max_uavs, "uavbench/fleet-k2-v0")  # a single-UAV agent


def test_a_spec_in_code_registers_the_same_way():
    spec = ua.AgentSpec(name="test-random-again", path="uavbench.agents.references.random_agent:RandomAgent", max_uavs=None)
    ua.register_agent(spec)
    try:
        assert isinstance(ua.make_agent("test-random-again"), ua.RandomAgent)
        with pytest.raises(ValueError, match="already registered"):
            ua.register_agent(spec)
    finally:
        del _REGISTRY["test-random-again"]


@pytest.mark.parametrize("bad, message", [
    ({"path": "no-colon"}, "path must be 'package.module:Class'"),
    ({"max_uavs": 0}, "max_uavs must be an int >= 1 or None"),
    ({"obs_mode": "pixels"}, "obs_mode must be one of"),
    ({"action_mode": "teleport"}, "action_mode must be one of"),
    ({"privileged": "yes"}, "privileged must be true or false"),
])
def test_a_bad_spec_is_refused_when_it_is_declared(bad, message):
    with pytest.raises(ValueError, match=message):
        ua.AgentSpec(**{"name": "x", "path": "m:C", **bad})


def test_a_spec_file_with_an_unknown_field_names_it(tmp_path: Path):
    (tmp_path / "x.toml").write_text('name = "x"\npath = "m:C"\nmax_agents = 2\n')
    with pytest.raises(ValueError, match="unknown field.*max_agents"):
        read_spec_file(tmp_path / "x.toml")


def test_a_spec_fixes_what_it_fixes():
    with pytest.raises(TypeError, match="fixes algo"):
        ua.make_agent("tlppo", algo="a2c")


def test_every_built_in_agent_has_one_spec_file_that_agrees_with_its_class():
    files = sorted(p.stem for p in SPEC_DIR.glob("*.toml"))
    assert files == ua.list_agents()
    for name in files:
        spec = ua.agent_spec(name)
        cls = spec.load()
        assert inspect.isclass(cls) and issubclass(cls, ua.Agent), name
        assert spec.privileged == cls.privileged, name
        assert spec.max_uavs == cls.max_uavs, name
        assert spec.training_note == cls.training_note, name
        assert spec.description, name


@pytest.mark.parametrize("name", [n for n in sorted(p.stem for p in SPEC_DIR.glob("*.toml"))
                                  if read_spec_file(SPEC_DIR / f"{n}.toml").presets])
def test_every_agent_with_tiers_refuses_an_unknown_one_alike(name):
    spec = ua.agent_spec(name)
    assert spec.tiers == ("paper", "quick", "smoke", "standard")
    with pytest.raises(ValueError, match=f"unknown tier 'smok' for agent '{name}' \\(did you mean 'smoke'\\?\\); "
                                         "its tiers are paper, quick, smoke, standard"):
        ua.make_agent(name, tier="smok")


def test_registering_imports_no_agent_code():
    import subprocess

    code = ("import sys, uavbench.agents as ua; ua.agent_spec('cellpick').tiers; "
            "assert 'torch' not in sys.modules and 'uavbench.agents.native.agent' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_subclass_of_a_reference_starts_from_the_reference_presets():
    pytest.importorskip("torch")
    from uavbench.agents.native.agent import NativeAgent

    class Mine(NativeAgent):
        name = "mine"

    assert Mine(tier="quick").config == NativeAgent(tier="quick").config
    with pytest.raises(ValueError, match="unknown tier 'huge' for agent 'cellpick'"):
        Mine(tier="huge")
