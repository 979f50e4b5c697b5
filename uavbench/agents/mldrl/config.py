"""Hyperparameters of MLDRL (Xiao et al., Sec. III-B, Table I) and their presets per budget tier."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ..training.grid_conv import CONV_CHANNELS, check_channels, check_network
from ..spec import builtin_preset
from ..training.training_reward import DEFAULT_TRAIN_REWARD

__all__ = ["MLDRLConfig"]

_DTYPES = ("float32", "float64")
_ACT_MODES = ("greedy", "sample")
_PHASES = ("before", "after")


@dataclass(frozen=True)
class MLDRLConfig:
    """Every hyperparameter of MLDRL; defaults are the paper's Table I where it gives one (docs/mldrl.md)."""

    I: int = 20
    """Tasks per meta-iteration (Table I: I = 20)."""
    W: int = 20
    """Trajectories (full episodes) per task and phase, training and validation (Table I: W = 20)."""
    M: int | None = None
    """Cap on meta-iterations (Table I: M = 100); None runs until the env-step budget is spent."""
    inner_lr: float = 0.1
    """alpha_1: step size of the inner policy-gradient update (eq. 19); chosen by tuning (docs/mldrl.md)."""
    n_inner_steps: int = 1
    """Inner gradient steps per task, all on the same W training trajectories."""
    max_kl: float = 0.01
    """epsilon: trust region of the meta step, mean KL(old || new) on the validation states (Table I)."""
    cg_iters: int = 10
    """Conjugate-gradient iterations for the meta step's natural-gradient direction."""
    cg_damping: float = 0.1
    """Damping lambda added to the Fisher-vector product: (F + lambda I) v."""
    fvp_subsample: float = 0.2
    """Fraction of the validation states the Fisher-vector products are computed on (1.0: all)."""
    ls_backtracks: int = 10
    """Backtracking line-search steps of the meta update (step fractions 1, r, r^2, ...)."""
    ls_ratio: float = 0.5
    """Shrink factor r of the backtracking line search."""
    gamma: float = 0.99
    """Discount per decision epoch (Table I's alpha_1 = 0.99, see docs/model.md)."""
    gae_lambda: float = 0.95
    """GAE lambda (Table I's alpha_2 = 0.95, see docs/model.md)."""
    normalize_advantages: bool = True
    """Standardise the advantages of each task's batch (mean 0, std 1) before every loss."""
    value_lr: float = 1e-3
    """Adam learning rate of the value function."""
    value_epochs: int = 2
    """Passes of Adam over each batch when fitting the value function."""
    value_minibatch: int = 2048
    """Minibatch size (states) of the value-function fit."""
    hidden: int = 512
    """Units in each of the two tanh hidden layers of the MLPs (of the one dense layer of the CNNs)."""
    network: str = "mlp"
    """Policy and value networks: "mlp" (the paper's, over the paper observation) or "cnn" (a small CNN
    over the grid observation, `obs_mode="grid"`; docs/mldrl.md "CNN over the grid")."""
    conv_channels: tuple[int, ...] = CONV_CHANNELS
    """network "cnn": output channels of its 3 x 3 conv layers (strides 2, 2, then 1; `uavbench.agents.training.grid_conv`)."""
    first_order: bool = False
    """First-order MAML: treat the inner update's Jacobian as the identity in the meta step."""
    pretrain_phases: tuple[str, ...] = ("before",)
    """Which layouts of the train tasks form the meta-training distribution ("before", "after")."""
    adapt_episodes: int | None = None
    """Episodes per adaptation batch (one inner update each); None: W."""
    adapt_lr: float | None = None
    """Step size of the adaptation updates; None: inner_lr (the step the meta-parameters were trained for)."""
    adapt_steps_per_batch: int | None = None
    """Gradient steps per adaptation batch; None: n_inner_steps."""
    task_chunk: int = 0
    """Tasks processed together (vmapped) in the inner and meta steps; 0: all I at once (more memory)."""
    act_mode: str = "sample"
    """How `act` picks actions: "sample" (seeded draws from the policy, the default: its argmax
    gets stuck in loops, docs/baselines.md "Training reward") or "greedy" (argmax)."""
    train_reward: str = DEFAULT_TRAIN_REWARD
    """What the rollouts are rewarded with: "aoi_drop" (J-aligned, default) or "paper" (eq. 14);
    `uavbench.agents.training.training_reward`. The env's reward and the scores are unaffected."""
    device: str = "cpu"
    """Torch device: "cpu", "cuda", "cuda:1", ... (nothing assumes a GPU)."""
    dtype: str = "float32"
    """Floating-point type of the networks and the learning ("float32"; "float64" for tests)."""
    seed: int = 0
    """Seed of the network initialisation, task sampling and action sampling."""

    def __post_init__(self) -> None:
        ints = {"I": 1, "W": 1, "n_inner_steps": 1, "cg_iters": 1, "ls_backtracks": 1, "value_epochs": 0,
                "value_minibatch": 1, "hidden": 1, "task_chunk": 0, "seed": 0}
        for name, low in ints.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < low:
                raise ValueError(f"MLDRLConfig.{name} must be an int >= {low}, got {value!r}")
        for name in ("M", "adapt_episodes", "adapt_steps_per_batch"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int) or value < 1):
                raise ValueError(f"MLDRLConfig.{name} must be None or an int >= 1, got {value!r}")
        for name in ("inner_lr", "max_kl", "value_lr"):
            if not getattr(self, name) > 0:
                raise ValueError(f"MLDRLConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if self.adapt_lr is not None and not self.adapt_lr > 0:
            raise ValueError(f"MLDRLConfig.adapt_lr must be None or > 0, got {self.adapt_lr!r}")
        if not self.cg_damping >= 0:
            raise ValueError(f"MLDRLConfig.cg_damping must be >= 0, got {self.cg_damping!r}")
        for name in ("gamma", "gae_lambda"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"MLDRLConfig.{name} must be in [0, 1], got {getattr(self, name)!r}")
        if not 0 < self.fvp_subsample <= 1:
            raise ValueError(f"MLDRLConfig.fvp_subsample must be in (0, 1], got {self.fvp_subsample!r}")
        if not 0 < self.ls_ratio < 1:
            raise ValueError(f"MLDRLConfig.ls_ratio must be in (0, 1), got {self.ls_ratio!r}")
        phases = tuple(self.pretrain_phases)
        if not phases or any(p not in _PHASES for p in phases) or len(set(phases)) != len(phases):
            raise ValueError(f"MLDRLConfig.pretrain_phases must be distinct entries of {_PHASES}, "
                             f"got {self.pretrain_phases!r}")
        object.__setattr__(self, "pretrain_phases", phases)
        check_network(self.network, "MLDRLConfig.network")
        object.__setattr__(self, "conv_channels", check_channels(self.conv_channels, "MLDRLConfig.conv_channels"))
        if self.act_mode not in _ACT_MODES:
            raise ValueError(f"MLDRLConfig.act_mode must be one of {_ACT_MODES}, got {self.act_mode!r}")
        from ..training.training_reward import check_train_reward

        check_train_reward(self.train_reward, "MLDRLConfig.train_reward")
        if self.dtype not in _DTYPES:
            raise ValueError(f"MLDRLConfig.dtype must be one of {_DTYPES}, got {self.dtype!r}")
        if not isinstance(self.device, str) or not self.device:
            raise ValueError(f"MLDRLConfig.device must be a torch device string, got {self.device!r}")

    # Derived -------------------------------------------------------------------------------
    @property
    def adapt_batch(self) -> int:
        """Episodes per adaptation batch."""
        return self.W if self.adapt_episodes is None else self.adapt_episodes

    @property
    def adapt_step_size(self) -> float:
        return self.inner_lr if self.adapt_lr is None else self.adapt_lr

    @property
    def adapt_grad_steps(self) -> int:
        return self.n_inner_steps if self.adapt_steps_per_batch is None else self.adapt_steps_per_batch

    def replace(self, **changes: Any) -> "MLDRLConfig":
        """A copy with `changes` applied (unknown names are a TypeError)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        out = dataclasses.asdict(self)
        out["pretrain_phases"] = list(self.pretrain_phases)
        out["conv_channels"] = list(self.conv_channels)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "MLDRLConfig":
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown MLDRLConfig field(s) {unknown}")
        data = dict(data)
        for name in ("pretrain_phases", "conv_channels"):
            if name in data:
                data[name] = tuple(data[name])
        return cls(**data)

    @classmethod
    def for_tier(cls, tier: str | None, **overrides: Any) -> "MLDRLConfig":
        """The preset of a budget tier (uavbench/agents/specs/mldrl.toml; docs/mldrl.md), with `overrides` applied;
        Table I for None, a ValueError listing the tiers for an unknown one."""
        return cls(**{**builtin_preset("mldrl", tier), **overrides})
