"""The registry of agents by name: `register_agent`, `list_agents`, `make_agent`.

    >>> from uavbench.agents import make_agent
    >>> make_agent("tour", time_limit_s=1.0)
    TourAgent(time_limit_s=1.0, ...)

A factory is any callable returning an `Agent` (usually the class itself); its keyword
arguments are the agent's configuration. Registering a name twice is an error; so is an
unknown name (with close matches) or an unknown configuration key (a TypeError naming it).
"""

from __future__ import annotations

import difflib
import inspect
import re
from dataclasses import dataclass
from typing import Any, Callable

from .base import Agent

__all__ = ["AgentSpec", "register_agent", "list_agents", "make_agent", "agent_spec"]

_NAME = re.compile(r"^[a-z0-9][a-z0-9_.\-]*$")


@dataclass(frozen=True)
class AgentSpec:
    """One registered agent."""

    name: str
    factory: Callable[..., Agent]
    description: str
    """One line for listings (the factory's docstring's first line by default)."""


_REGISTRY: dict[str, AgentSpec] = {}


def register_agent(name: str, factory: Callable[..., Agent], *, description: str | None = None) -> None:
    """Register `factory` (a callable returning an `Agent`) under `name` (lower case, no spaces)."""
    if not isinstance(name, str) or not _NAME.match(name):
        raise ValueError(f"agent name must be lower-case letters, digits, '-', '_' or '.', got {name!r}")
    if name in _REGISTRY:
        raise ValueError(f"agent {name!r} is already registered (by {_REGISTRY[name].factory!r})")
    if not callable(factory):
        raise TypeError(f"factory of agent {name!r} must be callable, got {type(factory).__name__}")
    if description is None:
        doc = inspect.getdoc(factory) or ""
        description = doc.strip().splitlines()[0] if doc.strip() else ""
    _REGISTRY[name] = AgentSpec(name, factory, description)


def list_agents() -> list[str]:
    """The registered agent names, sorted."""
    return sorted(_REGISTRY)


def agent_spec(name: str) -> AgentSpec:
    """The registration of `name`; a ValueError with close matches when unknown."""
    try:
        return _REGISTRY[name]
    except KeyError:
        close = difflib.get_close_matches(str(name), list(_REGISTRY), n=3)
        hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
        raise ValueError(f"unknown agent {name!r}{hint} Registered agents: {', '.join(list_agents())}") from None


def _check_config(name: str, factory: Callable[..., Agent], config: dict[str, Any]) -> None:
    try:
        signature = inspect.signature(factory)
    except (TypeError, ValueError):  # builtins without a signature: let the call decide
        return
    params = signature.parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    accepted = [n for n, p in params.items() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]
    unknown = [key for key in config if key not in accepted]
    if unknown:
        parts = []
        for key in unknown:
            close = difflib.get_close_matches(key, accepted, n=1)
            parts.append(repr(key) + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise TypeError(
            f"unknown config key(s) for agent {name!r}: {', '.join(parts)}; "
            f"accepted: {', '.join(accepted) if accepted else 'none'}"
        )


def make_agent(name: str, **config: Any) -> Agent:
    """A new agent `name` configured by `config` (the factory's keyword arguments)."""
    spec = agent_spec(name)
    _check_config(name, spec.factory, config)
    agent = spec.factory(**config)
    if not isinstance(agent, Agent):
        raise TypeError(f"factory of agent {name!r} returned {type(agent).__name__}, not a uavbench Agent")
    return agent
