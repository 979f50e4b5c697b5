"""The registry of agents by name: `register_agent(spec)`, `list_agents`, `agent_spec`, `make_agent`.

    >>> from uavbench.agents import make_agent
    >>> make_agent("tour", time_limit_s=1.0)
    TourAgent(time_limit_s=1.0, ...)

An agent is registered by its `AgentSpec` (`spec.py`): the built-in ones from their declarative files
in `uavbench/agents/specs/` (`register_spec_files`), a third party's by the same call or an entry point.
Registering a name twice is an error; so is an unknown name (with close matches) or an unknown
configuration key (a TypeError naming it).
"""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any

from .base import Agent
from .spec import SPEC_DIR, AgentSpec, read_spec_file

__all__ = ["AgentSpec", "register_agent", "register_spec_files", "list_agents", "make_agent", "agent_spec"]

_REGISTRY: dict[str, AgentSpec] = {}


def register_agent(spec: AgentSpec) -> AgentSpec:
    """Register `spec` under its name (a ValueError if the name is taken); returns it."""
    if not isinstance(spec, AgentSpec):
        raise TypeError(f"register_agent takes an AgentSpec (uavbench.agents.AgentSpec(name, 'module:Class', ...)), "
                        f"got {type(spec).__name__}")
    if spec.name in _REGISTRY:
        raise ValueError(f"agent {spec.name!r} is already registered (by {_REGISTRY[spec.name].path})")
    _REGISTRY[spec.name] = spec
    return spec


def register_spec_files(directory: str | Path = SPEC_DIR) -> list[str]:
    """Register every `*.toml` spec file of `directory` not registered yet (the built-ins by default)."""
    names = []
    for path in sorted(Path(directory).glob("*.toml")):
        spec = read_spec_file(path)
        if spec.name != path.stem:
            raise ValueError(f"{path}: a spec file is named after its agent ({spec.name!r})")
        if spec.name not in _REGISTRY:
            register_agent(spec)
            names.append(spec.name)
    return names


def list_agents() -> list[str]:
    """The registered agent names, sorted."""
    return sorted(_REGISTRY)


def agent_spec(name: str) -> AgentSpec:
    """The spec of `name`; a ValueError with close matches when unknown."""
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        close = difflib.get_close_matches(str(name), list(_REGISTRY), n=3)
        hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
        raise ValueError(f"unknown agent {name!r}{hint} Registered agents: {', '.join(list_agents())}") from None


def make_agent(name: str, **config: Any) -> Agent:
    """A new agent `name` configured by `config` (its class's keyword arguments; `tier` picks a preset)."""
    return agent_spec(name).make(**config)
