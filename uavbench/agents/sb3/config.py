"""Hyperparameters of the SB3 baselines: one TOML file per algorithm, resolved per tier and phase.

The files live in `uavbench/agents/configs/` (`ppo.toml`, `a2c.toml`, `dqn.toml`,
`ppo_shared.toml`), RL-Zoo style: every key carries a comment saying why it has its value.
A file holds

    algo = "ppo"
    [defaults]            every tier, every phase
    [defaults.adapt]      adaptation phase (transfer agents and controls alike)
    [defaults.finetune]   adaptation of the transfer agents only (e.g. DQN's short exploration)
    [tiers.<tier>]        overrides for one budget tier (smoke, quick, standard, paper: the tiers
                          of `uavbench.bench.protocol.tiers`), with [tiers.<tier>.adapt] and
                          [tiers.<tier>.finetune] likewise; a tier must have its section

resolved in that order (later wins): defaults, tier; then for the adaptation phase
defaults.adapt, tier.adapt; then for a transfer agent defaults.finetune, tier.finetune.
Keys are SB3 constructor arguments of the algorithm, plus our own (`OWN_KEYS`). An unknown
key, section or tier is an error naming the file and the close matches.
"""

from __future__ import annotations

import difflib
import inspect
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["ALGOS", "OWN_KEYS", "CONFIG_DIR", "SB3Config", "load_config", "config_path"]

#: The SB3 algorithms the baselines use.
ALGOS: tuple[str, ...] = ("ppo", "a2c", "dqn")
#: Where the shipped hyperparameter files are.
CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"
#: Keys of our own (not SB3 constructor arguments), with their meaning.
OWN_KEYS: dict[str, str] = {
    "n_envs": "env copies stepped together (one batched simulator)",
    "net_arch": "hidden layer sizes of the policy (and value) network (with network 'cnn': on top of the conv stack)",
    "network": "'mlp' (net_arch over the paper observation, default) or 'cnn' (the grid observation through "
               "the conv stack of uavbench.agents.training.grid_conv, then net_arch; single-UAV agents only)",
    "activation": "activation of the hidden layers: 'tanh' or 'relu'",
    "gamma_per_move": "fleet PPO: discount per own move; SB3's per-epoch gamma is its K-th root",
    "gae_lambda_per_move": "fleet PPO: GAE lambda per own move; SB3's per-epoch lambda is its K-th root",
    "exploration_steps": "DQN: env steps over which epsilon decays (absolute: chunked adaptation keeps one schedule)",
    "curve_points": "evaluations along the adaptation (the learning curve), the zero-shot one included",
    "train_reward": "what the agent trains on: 'aoi_drop' (J-aligned, default) or 'paper' (eq. 14); "
                    "uavbench.agents.training.training_reward",
    "normalize_reward": "scale training rewards by a running std of the discounted return (SB3 VecNormalize)",
    "act_mode": "how act() picks actions: 'greedy' (argmax) or 'sample' (from the policy, seeded by the harness)",
}
#: SB3 constructor arguments that the agent sets itself and a config file may not.
_RESERVED = {"self", "policy", "env", "seed", "device", "verbose", "policy_kwargs", "_init_setup_model",
             "tensorboard_log", "rollout_buffer_class", "rollout_buffer_kwargs", "replay_buffer_class",
             "replay_buffer_kwargs", "use_sde", "sde_sample_freq"}
_SECTIONS = ("adapt", "finetune")
_PHASES = ("pretrain", "adapt")


def _sb3_class(algo: str):
    from stable_baselines3 import A2C, DQN, PPO

    return {"ppo": PPO, "a2c": A2C, "dqn": DQN}[algo]


def _allowed_keys(algo: str) -> set[str]:
    params = inspect.signature(_sb3_class(algo).__init__).parameters
    return (set(params) - _RESERVED) | set(OWN_KEYS)


def config_path(name: str) -> Path:
    """The shipped config file `name` ("ppo", "a2c", "dqn", "ppo_shared")."""
    path = CONFIG_DIR / f"{name}.toml"
    if not path.is_file():
        known = sorted(p.stem for p in CONFIG_DIR.glob("*.toml"))
        raise ValueError(f"no SB3 config {name!r} in {CONFIG_DIR}; shipped configs: {known}")
    return path


@dataclass(frozen=True)
class SB3Config:
    """The resolved hyperparameters of one algorithm for one (tier, phase, transfer)."""

    algo: str
    tier: str
    phase: str
    """ "pretrain" or "adapt"."""
    transfer: bool
    n_envs: int
    net_arch: tuple[int, ...]
    activation: str
    sb3_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of the SB3 constructor (learning_rate, n_steps, ...)."""
    own: dict[str, Any] = field(default_factory=dict)
    """Our remaining keys (gamma_per_move, ...)."""
    source: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"algo": self.algo, "tier": self.tier, "phase": self.phase, "transfer": self.transfer,
                "n_envs": self.n_envs, "net_arch": list(self.net_arch), "activation": self.activation,
                "sb3_kwargs": dict(self.sb3_kwargs), "own": dict(self.own), "source": self.source}


def _unknown(kind: str, names: list[str], allowed: set[str] | tuple[str, ...], where: str) -> ValueError:
    parts = []
    for name in names:
        close = difflib.get_close_matches(name, list(allowed), n=1)
        parts.append(repr(name) + (f" (did you mean {close[0]!r}?)" if close else ""))
    return ValueError(f"{where}: unknown {kind} {', '.join(parts)}; allowed: {', '.join(sorted(allowed))}")


def _split(section: dict[str, Any], allowed: set[str], where: str) -> tuple[dict[str, Any], dict[str, dict]]:
    """Split a TOML table into its keys and its sub-sections (adapt, finetune); check both."""
    keys = {k: v for k, v in section.items() if not isinstance(v, dict)}
    subs = {k: v for k, v in section.items() if isinstance(v, dict)}
    bad = [k for k in keys if k not in allowed]
    if bad:
        raise _unknown("key(s)", bad, allowed, where)
    bad = [k for k in subs if k not in _SECTIONS]
    if bad:
        raise _unknown("section(s)", bad, _SECTIONS, where)
    for name, sub in subs.items():
        nested = [k for k, v in sub.items() if isinstance(v, dict)]
        if nested:
            raise ValueError(f"{where}.{name}: sections nest at most one level, found {nested}")
        bad = [k for k in sub if k not in allowed]
        if bad:
            raise _unknown("key(s)", bad, allowed, f"{where}.{name}")
    return keys, subs


def read_config_file(path: str | Path) -> dict[str, Any]:
    """Parse and check a config file; returns {"algo", "defaults", "tiers"}."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    algo = data.get("algo")
    if algo not in ALGOS:
        raise ValueError(f"{path}: 'algo' must be one of {ALGOS}, got {algo!r}")
    bad = [k for k in data if k not in ("algo", "description", "defaults", "tiers")]
    if bad:
        raise _unknown("top-level key(s)", bad, ("algo", "description", "defaults", "tiers"), str(path))
    allowed = _allowed_keys(algo)
    _split(data.get("defaults", {}), allowed, f"{path} [defaults]")
    tiers = data.get("tiers", {})
    for name, table in tiers.items():
        _split(table, allowed, f"{path} [tiers.{name}]")
    return {"algo": algo, "defaults": data.get("defaults", {}), "tiers": tiers, "path": str(path)}


def load_config(
    name_or_path: str | Path,
    *,
    tier: str,
    phase: str,
    transfer: bool,
    overrides: dict[str, Any] | None = None,
) -> SB3Config:
    """Resolve the hyperparameters of `name_or_path` (a shipped name or a TOML path).

    `overrides` (keys as in the file) are applied last, to both phases.
    """
    if phase not in _PHASES:
        raise ValueError(f"phase must be one of {_PHASES}, got {phase!r}")
    path = Path(name_or_path) if str(name_or_path).endswith(".toml") else config_path(str(name_or_path))
    data = read_config_file(path)
    if tier not in data["tiers"]:
        raise _unknown("tier", [tier], tuple(data["tiers"]), str(path))
    allowed = _allowed_keys(data["algo"])
    default_keys, default_subs = _split(data["defaults"], allowed, str(path))
    tier_keys, tier_subs = _split(data["tiers"].get(tier, {}), allowed, str(path))
    merged: dict[str, Any] = {**default_keys, **tier_keys}
    if phase == "adapt":
        merged.update(default_subs.get("adapt", {}))
        merged.update(tier_subs.get("adapt", {}))
        if transfer:
            merged.update(default_subs.get("finetune", {}))
            merged.update(tier_subs.get("finetune", {}))
    if overrides:
        bad = [k for k in overrides if k not in allowed]
        if bad:
            raise _unknown("override key(s)", bad, allowed, "overrides")
        merged.update(overrides)
    n_envs = merged.pop("n_envs", 1)
    if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"{path}: n_envs must be an int >= 1, got {n_envs!r}")
    net_arch = tuple(merged.pop("net_arch", (512, 512)))
    if not net_arch or not all(isinstance(u, int) and u > 0 for u in net_arch):
        raise ValueError(f"{path}: net_arch must be a non-empty list of positive ints, got {list(net_arch)}")
    activation = merged.pop("activation", "tanh")
    if activation not in ("tanh", "relu"):
        raise ValueError(f"{path}: activation must be 'tanh' or 'relu', got {activation!r}")
    own = {k: merged.pop(k) for k in list(merged) if k in OWN_KEYS}
    from ..training.training_reward import DEFAULT_TRAIN_REWARD, check_train_reward

    check_train_reward(own.setdefault("train_reward", DEFAULT_TRAIN_REWARD), f"{path}: train_reward")
    if own.setdefault("act_mode", "greedy") not in ("greedy", "sample"):
        raise ValueError(f"{path}: act_mode must be 'greedy' or 'sample', got {own['act_mode']!r}")
    if "network" in own:
        from ..training.grid_conv import check_network

        check_network(own["network"], f"{path}: network")
    if not isinstance(own.setdefault("normalize_reward", False), bool):
        raise ValueError(f"{path}: normalize_reward must be true or false, got {own['normalize_reward']!r}")
    return SB3Config(data["algo"], tier, phase, bool(transfer), n_envs, net_arch, activation, merged, own, str(path))
