"""Configuration of the agents trained by the native batched trainer, and its presets per budget tier."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from .ppo import PPOConfig

__all__ = ["NativeConfig", "CONTROLLERS", "ACT_MODES"]

CONTROLLERS: tuple[str, ...] = ("cell", "move", "fleet")
ACT_MODES: tuple[str, ...] = ("greedy", "sample")
_PHASES = ("before", "after")


@dataclass(frozen=True)
class NativeConfig:
    """What a native agent is (controller, network) and how it learns (PPO, imitation, adaptation)."""

    controller: str = "cell"
    """"cell": pick the next occupied cell (grid observation, `CellScorer`); "move": the paper's
    four moves (paper observation, the paper's MLP); "fleet": the cell picker for K >= 1 UAVs
    (`fleet.py`: two features more per cell, what the other UAVs are doing)."""
    width: int = 32
    """Width of the `CellScorer`'s layers."""
    attention: bool = False
    """One transformer-encoder layer over the candidates before scoring (tried: 2.5 x slower per
    step, no better at 2 M steps on paper-v0; off by default)."""
    max_candidates: int = 16
    """Cells the cell picker scores per decision: those of largest max-AoI (`CellController`)."""
    hidden: tuple[int, ...] = (512, 512)
    """Hidden layers of the paper's MLP (`MovePolicy`, Table I: two of 512 tanh units)."""
    ppo: PPOConfig = PPOConfig()
    """Pre-training hyperparameters (including the share spent imitating the teacher)."""
    teacher: str | None = "greedy"
    """Teacher of the imitation phase (`teachers.py`): "greedy" (the paper's max-AoI rule, read
    from the observation), "tour" (the next cell of a short tour of the train layout) or None
    (no imitation, PPO from the first step)."""
    pretrain_phases: tuple[str, ...] = ("before", "after")
    """Layouts of the train tasks pre-trained on."""
    adapt: bool = True
    """Fine-tune by PPO on the test task's layout during adaptation (False: keep the pre-trained policy)."""
    adapt_lr: float = 1e-4
    adapt_n_envs: int = 8
    """Copies per adaptation iteration (fewer when the chunk's budget is smaller)."""
    act_mode: str = "greedy"
    """"greedy": the most likely choice when evaluated; "sample": a seeded draw."""
    threads: int | None = None
    """torch threads while training (None: leave torch's setting, which the harness sets)."""

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"NativeConfig.controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.act_mode not in ACT_MODES:
            raise ValueError(f"NativeConfig.act_mode must be one of {ACT_MODES}, got {self.act_mode!r}")
        if self.teacher not in (None, "greedy", "tour"):
            raise ValueError(f"NativeConfig.teacher must be 'greedy', 'tour' or None, got {self.teacher!r}")
        if self.teacher is not None and self.controller == "move":
            raise ValueError(f"the {self.teacher} teacher picks cells: it needs controller='cell'")
        if not self.pretrain_phases or any(p not in _PHASES for p in self.pretrain_phases):
            raise ValueError(f"NativeConfig.pretrain_phases must be entries of {_PHASES}, got {self.pretrain_phases!r}")
        for name in ("width", "max_candidates", "adapt_n_envs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"NativeConfig.{name} must be an int >= 1, got {value!r}")
        if not self.adapt_lr > 0:
            raise ValueError(f"NativeConfig.adapt_lr must be > 0, got {self.adapt_lr!r}")

    @property
    def obs_mode(self) -> str:
        return "paper" if self.controller == "move" else "grid"

    def replace(self, **changes: Any) -> "NativeConfig":
        ppo_changes = {k: changes.pop(k) for k in list(changes) if k in {f.name for f in dataclasses.fields(PPOConfig)}}
        config = dataclasses.replace(self, **changes)
        return dataclasses.replace(config, ppo=config.ppo.replace(**ppo_changes)) if ppo_changes else config

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "NativeConfig":
        data = dict(data)
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - fields)
        if unknown:
            raise ValueError(f"unknown NativeConfig field(s) {unknown}")
        if isinstance(data.get("ppo"), dict):
            data["ppo"] = PPOConfig(**data["ppo"])
        for key in ("hidden", "pretrain_phases"):
            if key in data:
                data[key] = tuple(data[key])
        return cls(**data)
