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

FORMAT = "uavbench-mldrl"
FORMAT_VERSION = 1
META_FILE = "mldrl.json"
_SAFE = "weights.safetensors"
_PT = "weights.pt"


class CheckpointError(ValueError):
    """A checkpoint that is missing, corrupted, foreign or incompatible."""


def _have_safetensors() -> bool:
    try:
        import safetensors.torch  # noqa: F401
    except ImportError:
        return False
    return True


def library_versions() -> dict[str, str]:
    import numpy

    out = {"python": platform.python_version(), "torch": torch.__version__, "numpy": numpy.__version__}
    try:
        from importlib.metadata import version

        out["uavbench"] = version("uavbench")
    except Exception:  # noqa: BLE001 - not installed as a distribution
        out["uavbench"] = "unknown"
    return out


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def save_checkpoint(path: str | os.PathLike, meta: dict[str, Any], tensors: dict[str, torch.Tensor]) -> Path:
    """Write `tensors` and `meta` (JSON-ready) into the directory `path` (created if needed)."""
    root = Path(path)
    root.mkdir(parents=True, exist_ok=True)
    flat = {k: v.detach().to("cpu").contiguous() for k, v in tensors.items()}
    if _have_safetensors():
        from safetensors.torch import save_file

        weights = root / _SAFE
        save_file(flat, str(weights))
    else:
        weights = root / _PT
        torch.save(flat, weights)
    for stale in (_SAFE, _PT):
        if stale != weights.name and (root / stale).exists():
            (root / stale).unlink()
    full = {"format": FORMAT, "format_version": FORMAT_VERSION, **meta, "versions": library_versions(),
            "weights_file": weights.name, "weights_sha256": _sha256(weights)}
    (root / META_FILE).write_text(json.dumps(full, indent=2, sort_keys=True, allow_nan=True))
    return root


def load_checkpoint(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """Read a checkpoint directory written by `save_checkpoint`: (meta, tensors) or a CheckpointError."""
    root = Path(path)
    if root.is_file():
        raise CheckpointError(f"{root} is a file; an MLDRL checkpoint is a directory holding {META_FILE} and weights")
    meta_path = root / META_FILE
    if not meta_path.is_file():
        raise CheckpointError(f"{root} is not an MLDRL checkpoint: {META_FILE} is missing")
    try:
        meta = json.loads(meta_path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{meta_path} is corrupted: not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise CheckpointError(f"{meta_path} is not an MLDRL checkpoint (format {got!r}, expected {FORMAT!r})")
    if meta.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(f"{meta_path} has format_version {meta.get('format_version')!r}; this uavbench reads "
                              f"version {FORMAT_VERSION}")
    name = meta.get("weights_file")
    if name not in (_SAFE, _PT):
        raise CheckpointError(f"{meta_path} names an unknown weights file {name!r}")
    weights = root / name
    if not weights.is_file():
        raise CheckpointError(f"{root} is incomplete: {name} is missing")
    if _sha256(weights) != meta.get("weights_sha256"):
        raise CheckpointError(f"{weights} is corrupted: its sha256 does not match the one in {META_FILE}")
    try:
        if name == _SAFE:
            if not _have_safetensors():
                raise CheckpointError(f"{weights} needs the `safetensors` package to be read (pip install safetensors)")
            from safetensors.torch import load_file

            tensors = load_file(str(weights))
        else:
            tensors = torch.load(weights, map_location="cpu", weights_only=True)
    except CheckpointError:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of the reader means a bad file
        raise CheckpointError(f"{weights} could not be read as tensors: {type(exc).__name__}: {exc}") from None
    if not isinstance(tensors, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor)
                                                for k, v in tensors.items()):
        raise CheckpointError(f"{weights} does not hold a flat dict of named tensors")
    return meta, tensors
