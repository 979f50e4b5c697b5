"""Checkpoints of the SB3 agents that can be loaded from untrusted sources.

SB3's own `model.save` writes a zip whose `data` entry is partly *pickled* (cloudpickle of
schedules, spaces, ...): loading one runs code. A uavbench SB3 checkpoint is instead a
directory of two files:

    agent.json    format, format_version, the agent's settings and resolved hyperparameters,
                  training history, library versions, and the sha256 of weights.pt
    weights.pt    `torch.save` of {"policy": state_dict, "pretrained": state_dict or {}},
                  loaded with `torch.load(..., weights_only=True)` (tensors only, no code)

Anything else (a missing file, an SB3 zip, bad JSON, another format, a checksum mismatch, a
weights file that is not a dict of tensors) is a `CheckpointError` saying what is wrong.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
from pathlib import Path
from typing import Any

import torch

__all__ = ["CheckpointError", "FORMAT", "FORMAT_VERSION", "save_checkpoint", "load_checkpoint", "library_versions"]

FORMAT = "uavbench-sb3-agent"
FORMAT_VERSION = 1
_META = "agent.json"
_WEIGHTS = "weights.pt"


class CheckpointError(ValueError):
    """A checkpoint that is missing, corrupted, foreign or incompatible."""


def library_versions() -> dict[str, str]:
    import gymnasium
    import numpy
    import stable_baselines3

    from ... import __version__

    return {"uavbench": __version__, "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
            "gymnasium": gymnasium.__version__, "numpy": numpy.__version__, "python": platform.python_version()}


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def save_checkpoint(path: str | os.PathLike, meta: dict[str, Any], weights: dict[str, dict[str, torch.Tensor]]) -> Path:
    """Write `weights` and `meta` (plus format, versions, checksum) into the directory `path`."""
    root = Path(path)
    if root.exists() and not root.is_dir():
        raise CheckpointError(f"{root} exists and is not a directory; a checkpoint is a directory")
    root.mkdir(parents=True, exist_ok=True)
    cpu = {group: {k: v.detach().cpu().contiguous() for k, v in sd.items()} for group, sd in weights.items()}
    torch.save(cpu, root / _WEIGHTS)
    record = {"format": FORMAT, "format_version": FORMAT_VERSION, **meta, "versions": library_versions(),
              "weights_file": _WEIGHTS, "weights_sha256": _sha256(root / _WEIGHTS)}
    (root / _META).write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    return root


def load_checkpoint(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, dict[str, torch.Tensor]]]:
    """Read a checkpoint directory written by `save_checkpoint`; a `CheckpointError` if it is not one."""
    root = Path(path)
    if not root.exists():
        raise CheckpointError(f"no checkpoint at {root}")
    if not root.is_dir():
        hint = (" It looks like a zip archive (an SB3 model.save file?): those unpickle code and are not accepted."
                if _is_zip(root) else "")
        raise CheckpointError(f"{root} is a file; a uavbench SB3 checkpoint is a directory holding {_META} and "
                              f"{_WEIGHTS}.{hint}")
    meta_path = root / _META
    if not meta_path.is_file():
        raise CheckpointError(f"{root} holds no {_META}: not a uavbench SB3 checkpoint")
    try:
        meta = json.loads(meta_path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{meta_path} is not valid JSON (corrupted?): {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        found = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise CheckpointError(f"{meta_path}: format is {found!r}, expected {FORMAT!r}: not a uavbench SB3 checkpoint")
    if meta.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{meta_path}: format_version {meta.get('format_version')!r} is not supported "
                              f"(this uavbench reads version {FORMAT_VERSION})")
    weights_path = root / str(meta.get("weights_file", _WEIGHTS))
    if weights_path.parent != root or not weights_path.is_file():
        raise CheckpointError(f"{root}: weights file {meta.get('weights_file')!r} is missing")
    digest = _sha256(weights_path)
    if digest != meta.get("weights_sha256"):
        raise CheckpointError(f"{weights_path} is corrupted: its sha256 {digest[:12]}... does not match the "
                              f"{str(meta.get('weights_sha256'))[:12]}... recorded in {_META}")
    try:
        weights = torch.load(weights_path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for bad files (UnpicklingError, RuntimeError, ...)
        raise CheckpointError(f"{weights_path} could not be read as tensor weights: {exc}") from None
    if not isinstance(weights, dict) or not all(
        isinstance(sd, dict) and all(isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in sd.items())
        for sd in weights.values()
    ):
        raise CheckpointError(f"{weights_path} does not hold a dict of state dicts of tensors")
    return meta, weights


def _is_zip(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(4) == b"PK\x03\x04"
    except OSError:
        return False
