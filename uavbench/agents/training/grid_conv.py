"""The small conv stack over the grid observation that MLDRL and the SB3 baselines share (torch-free).

Input: the (6, C, C) grid observation of one UAV (`uavbench.core.observe`, channels first).
Layers: 3 x 3 convolutions with zero padding 1, each followed by tanh; the first two have
stride 2 (each halves the side, rounding up), the later ones stride 1. With the default channels
(16, 32, 32) on the 20 x 20 grid of Table I:

    (6, 20, 20) -> (16, 10, 10) -> (32, 5, 5) -> (32, 5, 5) = 800 features

Halving at once is what makes it cheap: a first layer of stride 1 (16 x 20 x 20 activations)
made every forward, gradient and Hessian-vector product about 4x slower on a CPU for the same 800
features (docs/mldrl.md, "CNN over the grid"). A 3 x 3 window of stride 2 still tells the cells
apart (each cell falls on its own kernel tap), so the UAV's cell is not lost.

This module holds the geometry only; `uavbench.agents.mldrl.cnn_policy` (pure functions of a dict of
tensors, for torch.func) and `uavbench.agents.sb3.cnn_extractor` (an SB3 features extractor) build the
same layers from it. docs/mldrl.md and docs/baselines.md, "CNN over the grid", explain the choice.
"""

from __future__ import annotations

from typing import Any, Sequence

__all__ = ["NETWORKS", "CONV_CHANNELS", "KERNEL", "PADDING", "conv_strides", "conv_layers", "conv_features",
           "check_network", "check_channels", "only_cnn"]

#: The network kinds of the learned references: the paper's MLP or the CNN over the grid.
NETWORKS: tuple[str, ...] = ("mlp", "cnn")
#: Output channels of the conv layers (the default stack).
CONV_CHANNELS: tuple[int, ...] = (16, 32, 32)
KERNEL = 3
PADDING = 1


def check_network(value: Any, where: str) -> str:
    """`value` if it is a network kind, else a ValueError naming `where` and the choices."""
    if value not in NETWORKS:
        raise ValueError(f"{where} must be one of {NETWORKS}, got {value!r}")
    return str(value)


def only_cnn(value: Any, who: str) -> None:
    """A ValueError unless `value` is "cnn": `who` is a CNN variant of a learned reference."""
    if value != "cnn":
        raise ValueError(f"{who} is the CNN variant (network='cnn'), got network={value!r}; use the registered "
                         "agent for the MLP")


def check_channels(value: Any, where: str) -> tuple[int, ...]:
    """`value` as a non-empty tuple of positive ints, else a ValueError naming `where`."""
    try:
        channels = tuple(value)
    except TypeError:
        channels = ()
    if not channels or not all(isinstance(c, int) and not isinstance(c, bool) and c > 0 for c in channels):
        raise ValueError(f"{where} must be a non-empty sequence of positive ints, got {value!r}")
    return channels


def conv_strides(n_layers: int) -> tuple[int, ...]:
    """Stride of every conv layer: 2 for the first two, 1 for the others."""
    return tuple(2 if k < 2 else 1 for k in range(int(n_layers)))


def conv_layers(in_shape: Sequence[int], channels: Sequence[int]) -> list[tuple[int, int, int, int]]:
    """(in_channels, out_channels, stride, output side) of every conv layer over a (ch, C, C) input."""
    ch, rows, cols = (int(s) for s in in_shape)
    if rows != cols:
        raise ValueError(f"the grid observation is square, got shape {tuple(in_shape)}")
    out, side = [], rows
    for c, stride in zip(channels, conv_strides(len(channels))):
        side = (side + 2 * PADDING - KERNEL) // stride + 1
        out.append((ch, int(c), stride, side))
        ch = int(c)
    return out


def conv_features(in_shape: Sequence[int], channels: Sequence[int]) -> int:
    """Length of the flattened output of the conv stack."""
    _, c, _, side = conv_layers(in_shape, channels)[-1]
    return c * side * side
