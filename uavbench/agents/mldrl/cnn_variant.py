"""MLDRL with the small CNN over the grid observation, as an agent class for `uavbench run`.

Not registered (the default benchmark keeps its agents and its speed); give it by reference:

    uavbench run --agents uavbench.agents.mldrl.cnn_variant:MLDRLCnn --tier quick ...

It is MLDRL with `network="cnn"` (docs/mldrl.md, "CNN over the grid"); the same agent without the
class: `make_agent("mldrl", network="cnn")`. The SB3 CNN variants are `uavbench.agents.sb3.cnn_variants`.
"""

from __future__ import annotations

from typing import Any

from ..training.grid_conv import only_cnn
from .agent import MLDRLAgent
from .config import MLDRLConfig

__all__ = ["MLDRLCnn"]


class MLDRLCnn(MLDRLAgent):
    """MLDRL with the small CNN over the grid observation (network="cnn"): MAML-TRPO, adapted by policy gradient."""

    name = "mldrl-cnn"

    def __init__(self, config: MLDRLConfig | dict | None = None, *, tier: str | None = None, seed: int | None = None,
                 param_overrides: dict[str, float] | None = None, **hyper: Any) -> None:
        only_cnn(hyper.pop("network", "cnn"), "MLDRLCnn")
        if seed is not None:
            hyper["seed"] = seed
        super().__init__(config, tier=tier, param_overrides=param_overrides, network="cnn", **hyper)

    @classmethod
    def load(cls, path, **changes: Any) -> "MLDRLCnn":
        """`MLDRLAgent.load` of a CNN checkpoint (a CheckpointError for an MLP one)."""
        return super().load(path, **{"network": "cnn", **changes})
