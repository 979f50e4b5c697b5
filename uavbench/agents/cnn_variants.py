"""The learned references with the small CNN over the grid observation, as agent classes for `uavbench run`.

Not registered (the default benchmark keeps its agents and its speed); give them by reference:

    uavbench run --agents uavbench.agents.cnn_variants:MLDRLCnn,uavbench.agents.cnn_variants:TLPPOCnn --tier quick ...

Each is its MLP reference with the network switched to the CNN (docs/mldrl.md and
docs/baselines.md, "CNN over the grid"): MLDRL with `network="cnn"`; the SB3 agents with the
overrides {"network": "cnn", "net_arch": [512]} (the conv stack, one 512-unit tanh layer, the
heads: the same network as MLDRL's CNN). The same agents without these classes:
`make_agent("mldrl", network="cnn")`, `make_agent("tlppo", overrides={"network": "cnn", "net_arch": [512]})`.
Importing this module imports torch and stable-baselines3.
"""

from __future__ import annotations

from typing import Any, ClassVar

from .mldrl.agent import MLDRLAgent
from .mldrl.config import MLDRLConfig
from .sb3.agent import SB3Agent

__all__ = ["MLDRLCnn", "SB3Cnn", "TLPPOCnn", "TLA2CCnn", "TLDQNCnn", "PPOCnn", "A2CCnn", "DQNCnn", "SB3_CNN_OVERRIDES"]

#: What the SB3 CNN agents add to their configuration.
SB3_CNN_OVERRIDES: dict[str, Any] = {"network": "cnn", "net_arch": [512]}


def _only_cnn(value: Any, who: str) -> None:
    if value != "cnn":
        raise ValueError(f"{who} is the CNN variant (network='cnn'), got network={value!r}; use the registered "
                         "agent for the MLP")


class MLDRLCnn(MLDRLAgent):
    """MLDRL with the small CNN over the grid observation (network="cnn"): MAML-TRPO, adapted by policy gradient."""

    name = "mldrl-cnn"

    def __init__(self, config: MLDRLConfig | dict | None = None, *, tier: str | None = None, seed: int | None = None,
                 param_overrides: dict[str, float] | None = None, **hyper: Any) -> None:
        _only_cnn(hyper.pop("network", "cnn"), "MLDRLCnn")
        if seed is not None:
            hyper["seed"] = seed
        super().__init__(config, tier=tier, param_overrides=param_overrides, network="cnn", **hyper)

    @classmethod
    def load(cls, path, **changes: Any) -> "MLDRLCnn":
        """`MLDRLAgent.load` of a CNN checkpoint (a CheckpointError for an MLP one)."""
        return super().load(path, **{"network": "cnn", **changes})


class SB3Cnn(SB3Agent):
    """An SB3 baseline with the conv stack over the grid observation (subclasses fix algo and transfer)."""

    algo_name: ClassVar[str] = "ppo"
    transfer_flag: ClassVar[bool] = True

    def __init__(self, *, tier: str = "smoke", device: str = "cpu", seed: int = 0, config: str | None = None,
                 overrides: dict[str, Any] | None = None, verbose: int = 0) -> None:
        merged = {**SB3_CNN_OVERRIDES, **(overrides or {})}
        _only_cnn(merged["network"], type(self).__name__)
        super().__init__(algo=self.algo_name, transfer=self.transfer_flag, tier=tier, device=device, seed=seed,
                         config=config, overrides=merged, verbose=verbose)


class TLPPOCnn(SB3Cnn):
    """TLPPO with the CNN over the grid: SB3 PPO pre-trained on pre-disaster layouts, fine-tuned on the task."""

    name = "tlppo-cnn"
    algo_name, transfer_flag = "ppo", True


class TLA2CCnn(SB3Cnn):
    """TLA2C with the CNN over the grid: SB3 A2C pre-trained on pre-disaster layouts, fine-tuned on the task."""

    name = "tla2c-cnn"
    algo_name, transfer_flag = "a2c", True


class TLDQNCnn(SB3Cnn):
    """TLDQN with the CNN over the grid: SB3 DQN pre-trained on pre-disaster layouts, fine-tuned on the task."""

    name = "tldqn-cnn"
    algo_name, transfer_flag = "dqn", True


class PPOCnn(SB3Cnn):
    """PPO (SB3) with the CNN over the grid, from scratch on the task: the control of TLPPOCnn."""

    name = "ppo-cnn"
    algo_name, transfer_flag = "ppo", False


class A2CCnn(SB3Cnn):
    """A2C (SB3) with the CNN over the grid, from scratch on the task: the control of TLA2CCnn."""

    name = "a2c-cnn"
    algo_name, transfer_flag = "a2c", False


class DQNCnn(SB3Cnn):
    """DQN (SB3) with the CNN over the grid, from scratch on the task: the control of TLDQNCnn."""

    name = "dqn-cnn"
    algo_name, transfer_flag = "dqn", False
