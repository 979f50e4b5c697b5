"""Checkpoints of the SB3 agents that can be loaded from untrusted sources.

SB3's own `model.save` writes a zip whose `data` entry is partly *pickled* (cloudpickle of
schedules, spaces, ...): loading one runs code. A uavbench SB3 checkpoint is instead a
directory of two files:

    agent.json    format, format_version, the agent's settings and resolved hyperparameters,
                  training history, library versions, and the sha256 of weights.pt
    weights.pt    `torch.save` of {"policy": state_dict, "pretrained": state_dict or {}},
                  loaded with `torch.load(..., weights_only=True)` (tensors only, no code)

Anything else (a missing file, an SB3 zip, bad JSON, another format, a checksum mismatch, a
weights file that is not a dict of tensors) is a `CheckpointError` saying what is wrong. The
reading and writing is the shared `uavbench.agents.checkpoint`; this module names the format.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from ..checkpoint import TORCH_FILE, CheckpointError, load_checkpoint_dir, save_checkpoint_dir
from ..checkpoint import library_versions as _library_versions

__all__ = ["CheckpointError", "FORMAT", "FORMAT_VERSION", "save_checkpoint", "load_checkpoint", "library_versions"]

FORMAT = "uavbench-sb3-agent"
FORMAT_VERSION = 1
_META = "agent.json"
_WEIGHTS = TORCH_FILE
_KIND = "a uavbench SB3 checkpoint"


def library_versions() -> dict[str, str]:
    return _library_versions("stable_baselines3", "gymnasium")


def save_checkpoint(path: str | os.PathLike, meta: dict[str, Any], weights: dict[str, dict[str, torch.Tensor]]) -> Path:
    """Write `weights` and `meta` (plus format, versions, checksum) into the directory `path`."""
    return save_checkpoint_dir(path, weights, meta, format=FORMAT, format_version=FORMAT_VERSION, meta_file=_META,
                               weights_files=(_WEIGHTS,), nested=True, versions=library_versions())


def load_checkpoint(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, dict[str, torch.Tensor]]]:
    """Read a checkpoint directory written by `save_checkpoint`; a `CheckpointError` if it is not one."""
    return load_checkpoint_dir(path, format=FORMAT, format_version=FORMAT_VERSION, kind_name=_KIND,
                               meta_file=_META, weights_files=(_WEIGHTS,), nested=True)
