"""MLDRL checkpoints that are safe to load from anywhere: tensors and JSON, never a pickle.

A checkpoint is a directory of two files:

    mldrl.json          format, format_version, the MLDRLConfig, the observation size and the
                        system parameters it was trained for, library versions, the training
                        history, and the sha256 of the weights file
    weights.safetensors (when the `safetensors` package is installed) or weights.pt
                        (`torch.save` of a flat {name: tensor} dict, read back with
                        `torch.load(..., weights_only=True)`: tensors only, no code runs)

Tensor names are "meta/<p>" (meta-parameters), "policy/<p>" (the current, possibly adapted
policy) and "value/<p>" (value function). Anything else (a missing file, bad JSON, another
format, a checksum mismatch, missing or misshapen tensors) is a `CheckpointError` saying what.
The reading and writing is the shared `uavbench.agents.checkpoint`; this module names the format.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch

from ..checkpoint import SAFETENSORS_FILE, TORCH_FILE, CheckpointError, load_checkpoint_dir, save_checkpoint_dir
from ..checkpoint import library_versions as _library_versions

__all__ = ["CheckpointError", "FORMAT", "FORMAT_VERSION", "save_checkpoint", "load_checkpoint", "library_versions"]

FORMAT = "uavbench-mldrl"
FORMAT_VERSION = 1
META_FILE = "mldrl.json"
_SAFE = SAFETENSORS_FILE
_PT = TORCH_FILE
_KIND = "an MLDRL checkpoint"


def library_versions() -> dict[str, str]:
    return _library_versions()


def save_checkpoint(path: str | os.PathLike, meta: dict[str, Any], tensors: dict[str, torch.Tensor]) -> Path:
    """Write `tensors` and `meta` (JSON-ready) into the directory `path` (created if needed)."""
    return save_checkpoint_dir(path, tensors, meta, format=FORMAT, format_version=FORMAT_VERSION,
                               meta_file=META_FILE, weights_files=(_SAFE, _PT), versions=library_versions())


def load_checkpoint(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """Read a checkpoint directory written by `save_checkpoint`: (meta, tensors) or a CheckpointError."""
    return load_checkpoint_dir(path, format=FORMAT, format_version=FORMAT_VERSION, kind_name=_KIND,
                               meta_file=META_FILE, weights_files=(_SAFE, _PT))
