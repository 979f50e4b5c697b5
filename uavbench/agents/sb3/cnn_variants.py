"""The SB3 baselines with the small CNN over the grid observation, as agent classes for `uavbench run`.

Not registered (the default benchmark keeps its agents and its speed); give them by reference:

    uavbench run --agents uavbench.agents.sb3.cnn_variants:TLPPOCnn,uavbench.agents.sb3.cnn_variants:PPOCnn ...

Each is its MLP reference with the overrides {"network": "cnn", "net_arch": [512]} (the conv stack, one
512-unit tanh layer, the heads: the same network as MLDRL's CNN, docs/baselines.md, "CNN over the grid");
the six classes are made from one table (`_SB3_VARIANTS`: algorithm and transfer setting). The same agents
without these classes: `make_agent("tlppo", overrides={"network": "cnn", "net_arch": [512]})`. MLDRL's CNN
variant is `uavbench.agents.mldrl.cnn_variant:MLDRLCnn`. Importing this module imports torch and
stable-baselines3.
"""

from __future__ import annotations

from typing import Any, ClassVar

from ..training.grid_conv import only_cnn
from .agent import SB3Agent

__all__ = ["SB3Cnn", "TLPPOCnn", "TLA2CCnn", "TLDQNCnn", "PPOCnn", "A2CCnn", "DQNCnn", "SB3_CNN_OVERRIDES"]

#: What the SB3 CNN agents add to their configuration.
SB3_CNN_OVERRIDES: dict[str, Any] = {"network": "cnn", "net_arch": [512]}


class SB3Cnn(SB3Agent):
    """An SB3 baseline with the conv stack over the grid observation (subclasses fix algo and transfer)."""

    algo_name: ClassVar[str] = "ppo"
    transfer_flag: ClassVar[bool] = True

    def __init__(self, *, tier: str = "smoke", device: str = "cpu", seed: int = 0, config: str | None = None,
                 overrides: dict[str, Any] | None = None, verbose: int = 0) -> None:
        merged = {**SB3_CNN_OVERRIDES, **(overrides or {})}
        only_cnn(merged["network"], type(self).__name__)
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
