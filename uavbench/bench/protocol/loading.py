"""`load_agent`: an agent reference (a string) to an agent factory.

Four forms, tried in this order:

    "tour"                          a name registered with `uavbench.agents.register_agent`
    "path/to/my_agent.py:MyAgent"   a class (or factory) in a Python file
    "my_package.agents:MyAgent"     a class (or factory) in an importable module
    "my-agent"                      an entry point named "my-agent" in the group "uavbench.agents"
                                    (`[project.entry-points."uavbench.agents"]` in a pyproject): an
                                    `AgentSpec` or a class

The result, an `AgentFactory`, holds the agent's `AgentSpec` (a registered one, or what the class says
about itself), which is all the harness reads; `make(seed=..., tier=...)` passes those keywords only
to a class whose signature names them (see docs/protocol.md, "Agents").
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.util
import inspect
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, Callable

from ...agents.base import Agent
from ...agents.spec import AgentSpec

__all__ = ["AgentFactory", "DescribedAgent", "load_agent", "check_agent_refs", "ENTRY_POINT_GROUP"]

#: The entry-point group third-party packages register their agents in.
ENTRY_POINT_GROUP = "uavbench.agents"


@dataclass(frozen=True)
class AgentFactory:
    """A resolved agent reference: its spec (what the harness reads), what kind of reference it was, its provenance."""

    ref: str
    """The reference as given."""
    kind: str
    """"registered", "file", "module" or "entry_point"."""
    spec: AgentSpec
    """The agent's spec: a registered one, or the one its class says about itself (`AgentSpec.of_class`)."""
    source: str
    """What pins the code beyond the uavbench version: "sha256:<file>" of a file or module, the
    distribution and version of an entry point, or "code:<sha256>" of a registered agent's code
    (`code_hash.registered_source`)."""
    load_ref: str
    """A reference that loads the same factory in another process (absolute path for files)."""
    display_name: str = ""
    """The name of an unregistered class on the leaderboards (its own `name`, else its `__name__`)."""

    @property
    def factory(self) -> Callable[..., Agent]:
        """The class (or factory) the spec names, imported now."""
        return self.spec.load()

    @property
    def name(self) -> str:
        """Display name: the registered name, else the `name` the class itself sets, else its `__name__`."""
        return self.ref if self.kind == "registered" else (self.display_name or self.spec.name)

    @property
    def privileged(self) -> bool | None:
        """The spec's `privileged` flag."""
        return self.spec.privileged

    @property
    def max_uavs(self) -> int | None:
        """The most UAVs the agent flies (the spec's `max_uavs`), None for any K."""
        return self.spec.max_uavs

    @property
    def training_note(self) -> str:
        """The spec's `training_note`, "" when it has none."""
        return self.spec.training_note

    def __call__(self, **config: Any) -> Agent:
        return self.spec.make(**config)

    def make(self, **harness_kwargs: Any) -> Agent:
        """Build the agent, passing those of `harness_kwargs` (seed, tier) its class names."""
        return self.spec.make_for_harness(**harness_kwargs)


def _own_name(factory: Any) -> str:
    """The `name` a class sets itself (an inherited one is not used: a subclass of a reference must not appear
    under its name), else its `__name__`."""
    own = vars(factory).get("name", "") if inspect.isclass(factory) else ""
    return own if isinstance(own, str) and own else getattr(factory, "__name__", "agent")


def _resolved(ref: str, kind: str, found: Any, source: str, load_ref: str, where: str) -> AgentFactory:
    """The factory of an object a reference resolved to: an `AgentSpec` as it is, a class by what it says of itself."""
    if isinstance(found, AgentSpec):
        return AgentFactory(ref, kind, found, source, load_ref, found.name)
    if not callable(found):
        raise ValueError(f"{where} is a {type(found).__name__}, not a class, factory or AgentSpec")
    name = _own_name(found)
    return AgentFactory(ref, kind, AgentSpec.of_class(found, name=name), source, load_ref, name)


def _elsewhere(**_: Any) -> Agent:
    raise RuntimeError("this agent lives in its own process: build it there (uavbench.bench.submission.remote)")


@dataclass(frozen=True)
class DescribedAgent(AgentFactory):
    """An agent known here only by what its own (sandboxed) process described: it is never imported here."""

    described_name: str = ""
    described_privileged: bool = False

    @property
    def name(self) -> str:
        return self.described_name or self.ref

    @property
    def privileged(self) -> bool | None:
        return self.described_privileged

    @classmethod
    def of(cls, ref: str, kind: str, source: str, load_ref: str, name: str, privileged: bool) -> "DescribedAgent":
        """A description of `ref` (its factory refuses to build here)."""
        spec = AgentSpec(name="described", path=f"{__name__}:_elsewhere", max_uavs=None, privileged=bool(privileged))
        return cls(ref, kind, spec, source, load_ref, "", name, bool(privileged))


def _sha256_file(path: Path) -> str:
    return "sha256:" + hashlib.sha256(path.read_bytes()).hexdigest()


def _attr(obj: Any, dotted: str, where: str) -> Any:
    for part in dotted.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            names = [n for n in dir(obj) if not n.startswith("_")]
            close = difflib.get_close_matches(part, names, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"{where} has no attribute {part!r}{hint}") from None
    if not callable(obj) and not isinstance(obj, AgentSpec):
        raise ValueError(f"{where}:{dotted} is a {type(obj).__name__}, not a class, factory or AgentSpec")
    return obj


def _from_file(ref: str, path_text: str, attr: str) -> AgentFactory:
    path = Path(path_text).expanduser().resolve()
    if not path.is_file():
        raise ValueError(f"agent file {path_text!r} does not exist (from reference {ref!r})")
    digest = _sha256_file(path)
    module_name = f"uavbench_agent_{digest[7:23]}"
    module = sys.modules.get(module_name)
    if module is None:
        spec = importlib.util.spec_from_file_location(module_name, path)
        if spec is None or spec.loader is None:
            raise ValueError(f"cannot import {path_text!r} as a Python file")
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module  # dataclasses and pickling look the module up by name
        try:
            spec.loader.exec_module(module)
        except BaseException:
            del sys.modules[module_name]
            raise
    return _resolved(ref, "file", _attr(module, attr, path_text), digest, f"{path}:{attr}", path_text)


def _from_module(ref: str, module_name: str, attr: str) -> AgentFactory:
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            raise ValueError(f"no module named {module_name!r} (from reference {ref!r})") from None
        raise
    file = getattr(module, "__file__", None)
    source = _sha256_file(Path(file)) if file and Path(file).is_file() else ""
    return _resolved(ref, "module", _attr(module, attr, module_name), source, ref, module_name)


def _entry_points() -> list[metadata.EntryPoint]:
    return list(metadata.entry_points(group=ENTRY_POINT_GROUP))


def load_agent(ref: str) -> AgentFactory:
    """The factory of the agent `ref` (see the module doc for the four forms).

    An unknown reference is a ValueError naming the registered agents and entry points.
    """
    if not isinstance(ref, str) or not ref.strip():
        raise ValueError(f"an agent reference must be a non-empty string, got {ref!r}")
    ref = ref.strip()
    if ":" in ref:
        left, _, attr = ref.rpartition(":")
        if not left or not attr:
            raise ValueError(f"agent reference {ref!r} must be 'file.py:Class' or 'package.module:Class'")
        if left.endswith(".py") or "/" in left or "\\" in left:
            return _from_file(ref, left, attr)
        return _from_module(ref, left, attr)
    from ...agents import agent_spec, list_agents  # registers the references

    if ref in list_agents():
        from .code_hash import registered_source

        spec = agent_spec(ref)
        return AgentFactory(ref, "registered", spec, registered_source(spec), ref)
    points = _entry_points()
    for ep in points:
        if ep.name == ref:
            dist = getattr(ep, "dist", None)
            source = f"{dist.metadata['Name']}=={dist.version}" if dist is not None else ep.value
            return _resolved(ref, "entry_point", ep.load(), source, ref, f"entry point {ref!r} ({ep.value})")
    known = list_agents() + sorted({ep.name for ep in points})
    close = difflib.get_close_matches(ref, known, n=3)
    hint = f"; did you mean {' or '.join(map(repr, close))}?" if close else ""
    raise ValueError(
        f"unknown agent {ref!r}{hint} Known: {', '.join(known)}; or give 'path/file.py:Class' "
        f"or 'package.module:Class'"
    )


def _ref_problem(ref: str, known: list[str]) -> str | None:
    """Why `ref` cannot name an agent, found without importing anything; None when it may."""
    if not isinstance(ref, str) or not ref.strip():
        return f"an agent reference must be a non-empty string, got {ref!r}"
    ref = ref.strip()
    if ":" in ref:
        left, _, attr = ref.rpartition(":")
        if not left or not attr:
            return f"agent reference {ref!r} must be 'file.py:Class' or 'package.module:Class'"
        if left.endswith(".py") or "/" in left or "\\" in left:
            path = Path(left).expanduser()
            return None if path.is_file() else f"agent file {left!r} does not exist (from reference {ref!r})"
        from importlib.machinery import PathFinder

        top = left.split(".")[0]
        if top in sys.modules or PathFinder.find_spec(top, sys.path) is not None:
            return None
        return f"no module named {top!r} (from reference {ref!r})"
    if ref in known:
        return None
    close = difflib.get_close_matches(ref, known, n=3)
    hint = f" (did you mean {' or '.join(map(repr, close))}?)" if close else ""
    return f"unknown agent {ref!r}{hint}"


def check_agent_refs(refs: list[str] | tuple[str, ...]) -> None:
    """Refuse, before anything runs, the references that cannot name an agent (unknown names with their
    close matches, missing files, missing modules): one ValueError listing every problem."""
    from ...agents import list_agents

    known = list_agents() + sorted({ep.name for ep in _entry_points()})
    problems = [p for p in (_ref_problem(r, known) for r in refs) if p]
    if problems:
        raise ValueError("; ".join(problems) + f". Known agents: {', '.join(known)}; or give 'path/file.py:Class' "
                         "or 'package.module:Class'")
