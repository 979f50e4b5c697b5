"""The learned references with the small CNN over the grid observation, as agent classes for `uavbench run`.

Not registered (the default benchmark keeps its agents and its speed); give them by reference:

    uavbench run --agents uavbench.agents.cnn_variants:MLDRLCnn,uavbench.agents.cnn_variants:TLPPOCnn --tier quick ...

Each is its MLP reference with the network switched to the CNN (docs/mldrl.md and
docs/baselines.md, "CNN over the grid"): MLDRL with `network="cnn"`; the SB3 agents with the
overrides {"network": "cnn", "net_arch": [512]} (the conv stack, one 512-unit tanh layer, the
heads: the same network as MLDRL's CNN); the six SB3 classes are made from one table (`_SB3_VARIANTS`:
algorithm and transfer setting). The same agents without these classes:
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


def _sb3_cnn(class_name: str, name: str, algo: str, transfer: bool) -> type[SB3Cnn]:
    """The `SB3Cnn` of one algorithm and transfer setting, a module-level class named `class_name`."""
    label = algo.upper()
    doc = (f"TL{label} with the CNN over the grid: SB3 {label} pre-trained on pre-disaster layouts, fine-tuned on "
           "the task." if transfer else
           f"{label} (SB3) with the CNN over the grid, from scratch on the task: the control of TL{label}Cnn.")
    return type(class_name, (SB3Cnn,), {"__module__": __name__, "__qualname__": class_name, "__doc__": doc,
                                        "name": name, "algo_name": algo, "transfer_flag": transfer})


#: class name, display name, algo, transfer
_SB3_VARIANTS = (("TLPPOCnn", "tlppo-cnn", "ppo", True), ("TLA2CCnn", "tla2c-cnn", "a2c", True),
                 ("TLDQNCnn", "tldqn-cnn", "dqn", True), ("PPOCnn", "ppo-cnn", "ppo", False),
                 ("A2CCnn", "a2c-cnn", "a2c", False), ("DQNCnn", "dqn-cnn", "dqn", False))
TLPPOCnn, TLA2CCnn, TLDQNCnn, PPOCnn, A2CCnn, DQNCnn = (_sb3_cnn(*row) for row in _SB3_VARIANTS)
