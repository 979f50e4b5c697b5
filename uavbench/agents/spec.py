"""`AgentSpec`: everything the harness and the leaderboards know of an agent, declared before it is imported.

    >>> from uavbench.agents import agent_spec
    >>> spec = agent_spec("cellpick")            # from uavbench/agents/specs/cellpick.toml; imports no torch
    >>> spec.path, spec.max_uavs, spec.tiers
    ('uavbench.agents.native.agent:NativeAgent', 1, ('paper', 'quick', 'smoke', 'standard'))
    >>> agent = spec.make(tier="quick", seed=0)  # imports the class now

A built-in agent is one declarative file `uavbench/agents/specs/<name>.toml` (the fields below, and
`[presets.<tier>]` tables: the keyword arguments its class applies at that tier); a third party's is an
`AgentSpec` in its own package (an entry point of the group "uavbench.agents", docs/submit.md), or just a
class whose own attributes say the same (`AgentSpec.of_class`). Either way `register_agent(spec)`.
"""

from __future__ import annotations

import difflib
import importlib
import inspect
import re
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping

from ..core.macro import ACTION_MODES as _CORE_ACTION_MODES
from ..core.observe import OBS_MODES as _CORE_OBS_MODES
from .base import Agent

__all__ = ["AgentSpec", "ACTION_MODES", "OBS_MODES", "SPEC_DIR", "read_spec_file", "spec_file_of", "builtin_preset"]

#: How an agent's actions are read: "step" (one of the four moves per decision; another branch adds "cell").
ACTION_MODES: tuple[str, ...] = _CORE_ACTION_MODES  # "step" (the paper's moves) or "cell" (fly to a cell)
#: The observations an agent may ask for (`uavbench.core.observe`).
OBS_MODES: tuple[str, ...] = _CORE_OBS_MODES  # "paper", "grid" or "cells" (the per-cell table)
#: Where the built-in agents' spec files are.
SPEC_DIR = Path(__file__).resolve().parent / "specs"

_NAME = re.compile(r"^[a-z0-9][a-z0-9_.\-]*$")
_PATH = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")
_FIELDS = ("name", "path", "description", "max_uavs", "privileged", "obs_mode", "action_mode", "training_note",
           "fixed", "presets", "code", "extra")


def _frozen(mapping: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType({k: _frozen(v) if isinstance(v, Mapping) else v for k, v in mapping.items()})


@dataclass(frozen=True)
class AgentSpec:
    """One agent as the harness sees it: where its class is, what it can fly, its presets per tier."""

    name: str
    """The registry name (lower case, digits, '-', '_', '.')."""
    path: str
    """"package.module:Class" (or a factory function): imported only when an agent is made."""
    description: str = ""
    """One line for listings."""
    max_uavs: int | None = 1
    """The most UAVs it flies (1: single-UAV); None for any K. Variants of more UAVs are "not applicable"."""
    privileged: bool = False
    """True if it reads `context.world` (knows the sensor map); labelled so on the leaderboards."""
    obs_mode: str = "paper"
    """The observations it acts on by default: "paper" or "grid"."""
    action_mode: str = "step"
    """How its actions are read (`ACTION_MODES`)."""
    training_note: str = ""
    """How it learns besides RL on its own reward, when a reader should know (shown beside its name)."""
    fixed: Mapping[str, Any] = field(default_factory=dict)
    """Keyword arguments its class always gets (e.g. `algo="ppo"` of an SB3 baseline); a caller may not change them."""
    presets: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """Tier name -> the keyword arguments of its class at that tier (`preset`, `make`); empty: tier-free."""
    code: tuple[str, ...] = ()
    """The modules (or files under uavbench/agents) its code fingerprint covers besides `path`'s module and
    what they import (`uavbench.bench.protocol.code_hash`)."""
    extra: str = ""
    """The optional dependency group it needs ("learn": torch), named in the error when it is missing."""
    loaded: Any = field(default=None, compare=False, repr=False)
    """The class itself, for a spec made from one already imported (`of_class`); then `path` is informational."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME.match(self.name):
            raise ValueError(f"agent name must be lower-case letters, digits, '-', '_' or '.', got {self.name!r}")
        if self.loaded is None and (not isinstance(self.path, str) or not _PATH.match(self.path)):
            raise ValueError(f"agent {self.name!r}: path must be 'package.module:Class', got {self.path!r}")
        if self.max_uavs is not None and (isinstance(self.max_uavs, bool) or not isinstance(self.max_uavs, int)
                                          or self.max_uavs < 1):
            raise ValueError(f"agent {self.name!r}: max_uavs must be an int >= 1 or None, got {self.max_uavs!r}")
        if not isinstance(self.privileged, bool):
            raise ValueError(f"agent {self.name!r}: privileged must be true or false, got {self.privileged!r}")
        if self.obs_mode not in OBS_MODES:
            raise ValueError(f"agent {self.name!r}: obs_mode must be one of {OBS_MODES}, got {self.obs_mode!r}")
        if self.action_mode not in ACTION_MODES:
            raise ValueError(f"agent {self.name!r}: action_mode must be one of {ACTION_MODES}, "
                             f"got {self.action_mode!r}")
        object.__setattr__(self, "fixed", _frozen(dict(self.fixed)))
        object.__setattr__(self, "presets", _frozen({str(k): dict(v) for k, v in dict(self.presets).items()}))
        object.__setattr__(self, "code", tuple(self.code))

    # ------------------------------------------------------------------ tiers
    @property
    def tiers(self) -> tuple[str, ...]:
        """The tiers it has presets for, sorted; empty when it takes no tier."""
        return tuple(sorted(self.presets))

    def preset(self, tier: str | None) -> dict[str, Any]:
        """The keyword arguments of `tier` (a copy); {} for None or a tier-free agent; an unknown tier is a
        ValueError listing its tiers (the one behaviour of every agent)."""
        if tier is None or not self.presets:
            return {}
        if tier not in self.presets:
            close = difflib.get_close_matches(str(tier), list(self.presets), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"unknown tier {tier!r} for agent {self.name!r}{hint}; its tiers are "
                             f"{', '.join(self.tiers)}")
        return {k: dict(v) if isinstance(v, Mapping) else v for k, v in self.presets[tier].items()}

    # ------------------------------------------------------------------ building
    @property
    def module(self) -> str:
        """The module `path` names."""
        return self.path.partition(":")[0]

    def load(self) -> Callable[..., Agent]:
        """Import and return the class (or factory) `path` names."""
        if self.loaded is not None:
            return self.loaded
        module_name, _, attr = self.path.partition(":")
        try:
            obj: Any = importlib.import_module(module_name)
        except ImportError as exc:
            if self.extra:
                raise ImportError(f"agent {self.name!r} needs the optional dependencies: "
                                  f"pip install 'uavbench[{self.extra}]' ({exc})") from exc
            raise
        for part in attr.split("."):
            try:
                obj = getattr(obj, part)
            except AttributeError:
                raise ValueError(f"agent {self.name!r}: {module_name} has no attribute {part!r}") from None
        if not callable(obj):
            raise ValueError(f"agent {self.name!r}: {self.path} is a {type(obj).__name__}, not a class or factory")
        return obj

    def accepted_keywords(self) -> tuple[list[str], bool]:
        """(the keyword arguments the class names, whether it takes any **keywords)."""
        try:
            params = inspect.signature(self.load()).parameters
        except (TypeError, ValueError):  # builtins without a signature: let the call decide
            return [], True
        names = [n for n, p in params.items() if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)]
        return names, any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values())

    def make(self, **config: Any) -> Agent:
        """A new agent: the class called with `fixed`, the preset of `tier` and `config`.

        A `tier` is checked against `tiers` (for every agent alike). A class that takes no `tier` gets its
        preset's keywords from here; one that does (the built-in learners) applies its preset itself, so
        that building it directly, `NativeAgent(tier="quick")`, gives the same agent.
        """
        names, any_keyword = self.accepted_keywords()
        if "tier" in config:
            preset = self.preset(config["tier"])  # an unknown tier fails here
            if "tier" not in names:
                config.pop("tier")
                config = {**preset, **config}
        clash = sorted(set(config) & set(self.fixed))
        if clash:
            raise TypeError(f"agent {self.name!r} fixes {', '.join(clash)} (its spec: "
                            f"{', '.join(f'{k}={self.fixed[k]!r}' for k in clash)})")
        unknown = [] if any_keyword else [k for k in config if k not in names]
        if unknown:
            parts = []
            for key in unknown:
                close = difflib.get_close_matches(key, names, n=1)
                parts.append(repr(key) + (f" (did you mean {close[0]!r}?)" if close else ""))
            shown = [n for n in names if n not in self.fixed]
            raise TypeError(f"unknown config key(s) for agent {self.name!r}: {', '.join(parts)}; "
                            f"accepted: {', '.join(shown) if shown else 'none'}")
        agent = self.load()(**{**self.fixed, **config})
        if not isinstance(agent, Agent):
            raise TypeError(f"agent {self.name!r} ({self.path}) built a {type(agent).__name__}, not a uavbench Agent")
        return agent

    def make_for_harness(self, **harness_kwargs: Any) -> Agent:
        """Build the agent, passing those of `harness_kwargs` (seed, tier) its class names (the tier also
        when the spec has presets)."""
        names, _ = self.accepted_keywords()
        return self.make(**{k: v for k, v in harness_kwargs.items()
                            if k in names or (k == "tier" and self.presets)})

    # ------------------------------------------------------------------ other sources
    @classmethod
    def of_class(cls, factory: Any, name: str | None = None) -> "AgentSpec":
        """The spec a class (or factory) of a third party says about itself: its own `name`, `privileged`,
        `obs_mode`, `max_uavs`, `training_note` and `action_mode` attributes (the `Agent` defaults else)."""
        def own(attr: str, default: Any) -> Any:
            value = getattr(factory, attr, default) if inspect.isclass(factory) else default
            return default if value is None and default is not None else value

        max_uavs = getattr(factory, "max_uavs", None) if inspect.isclass(factory) else None
        max_uavs = max_uavs if isinstance(max_uavs, int) and not isinstance(max_uavs, bool) else None
        label = name or (own("name", "") or getattr(factory, "__name__", "agent"))
        note = own("training_note", "")
        return cls(name=_slug(label), path=f"{factory.__module__}:{getattr(factory, '__qualname__', label)}",
                   loaded=factory,
                   description=(inspect.getdoc(factory) or "").strip().split("\n")[0],
                   max_uavs=max_uavs, privileged=bool(own("privileged", False)),
                   obs_mode=own("obs_mode", "paper") if own("obs_mode", "paper") in OBS_MODES else "paper",
                   action_mode=own("action_mode", "step"), training_note=note if isinstance(note, str) else "")


def _slug(text: str) -> str:
    slug = re.sub(r"[^a-z0-9_.\-]+", "-", str(text).lower()).strip("-")
    return slug if slug and _NAME.match(slug) else "agent"


def read_spec_file(path: str | Path) -> AgentSpec:
    """The `AgentSpec` of a declarative file (TOML: the spec's fields, `[presets.<tier>]`, `[fixed]`)."""
    path = Path(path)
    data = tomllib.loads(path.read_text())
    unknown = sorted(set(data) - set(_FIELDS))
    if unknown:
        raise ValueError(f"{path}: unknown field(s) {', '.join(unknown)}; a spec has {', '.join(_FIELDS)}")
    if data.get("max_uavs") == "any":
        data["max_uavs"] = None
    if isinstance(data.get("presets"), str):  # a hyperparameter file of its own (the SB3 baselines): its [tiers.*]
        shared = path.parent.parent / data["presets"]
        data["presets"] = tomllib.loads(shared.read_text()).get("tiers", {})
        data["code"] = [*data.get("code", []), str(shared.relative_to(path.parent.parent))]
    try:
        return AgentSpec(**data)
    except TypeError as exc:
        raise ValueError(f"{path}: {exc}") from None


def spec_file_of(name: str) -> Path:
    """The spec file of the built-in agent `name`."""
    return SPEC_DIR / f"{name}.toml"


@lru_cache(maxsize=None)
def _builtin(name: str) -> AgentSpec:
    return read_spec_file(spec_file_of(name))


def builtin_preset(name: str | type, tier: str | None) -> dict[str, Any]:
    """The preset of `tier` in the built-in agent `name`'s spec file (what its class applies; see `AgentSpec.preset`).

    `name` may be the class: then the spec of the nearest class of its MRO that names a built-in agent
    (a subclass of a reference starts from the reference's presets)."""
    if isinstance(name, type):
        own = [vars(k).get("name") for k in name.__mro__]
        found = next((n for n in own if isinstance(n, str) and n and spec_file_of(n).is_file()), None)
        if found is None:
            raise ValueError(f"{name.__name__} is no built-in agent nor a subclass of one: it has no presets")
        name = found
    return _builtin(name).preset(tier)
