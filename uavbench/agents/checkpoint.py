"""Checkpoint directories that are safe to load from anywhere: tensors and JSON, never a pickle.

Shared by the MLDRL (`uavbench.agents.mldrl.checkpoint`) and SB3 (`uavbench.agents.sb3.checkpoint`)
agents, each of which names its own format, meta file and weights files. A checkpoint is a
directory of two files:

    <meta file>.json    format, format_version, the agent's own metadata, library versions, the
                        name of the weights file and its sha256
    weights.safetensors (flat payloads, when allowed and the `safetensors` package is installed) or
    weights.pt          (`torch.save` of the payload, read back with
                        `torch.load(..., weights_only=True)`: tensors only, no code runs)

The payload is either flat, {name: tensor}, or nested, {group: {name: tensor}} (`nested=True`,
always stored with `torch.save`, whose format holds nested dicts). Anything else (a missing path, a
file instead of a directory, bad JSON, another format or format version, an unknown or missing
weights file, a checksum mismatch, a weights file that is not tensors of the expected shape of
dict) is a `CheckpointError` saying what is wrong.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import torch

__all__ = ["CheckpointError", "SAFETENSORS_FILE", "TORCH_FILE", "save_checkpoint_dir", "load_checkpoint_dir",
           "library_versions", "sha256_file"]

SAFETENSORS_FILE = "weights.safetensors"
TORCH_FILE = "weights.pt"


class CheckpointError(ValueError):
    """A checkpoint that is missing, corrupted, foreign or incompatible."""


def have_safetensors() -> bool:
    try:
        import safetensors.torch  # noqa: F401
    except ImportError:
        return False
    return True


def library_versions(*extra: str) -> dict[str, str]:
    """Versions of python, uavbench, torch, numpy and of the modules named in `extra` (their `__version__`)."""
    import importlib

    import numpy

    from .. import __version__

    out = {"python": platform.python_version(), "uavbench": __version__, "torch": torch.__version__,
           "numpy": numpy.__version__}
    for name in extra:
        out[name] = str(getattr(importlib.import_module(name), "__version__", "unknown"))
    return out


def sha256_file(path: str | os.PathLike) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _file_hint(path: Path) -> str:
    """A sentence on what a file that should have been a checkpoint directory looks like, or ""."""
    try:
        with open(path, "rb") as f:
            head = f.read(4)
    except OSError:
        return ""
    if head == b"PK\x03\x04":
        return (" It looks like a zip archive (an SB3 model.save or torch.save file?): those unpickle code and are "
                "not accepted.")
    if head[:1] == b"\x80":
        return " It looks like a Python pickle: those run code when loaded and are not accepted."
    return ""


def _is_flat(obj: Any) -> bool:
    return isinstance(obj, dict) and all(isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in obj.items())


def save_checkpoint_dir(root: str | os.PathLike, tensors: Mapping[str, Any], meta: Mapping[str, Any], *,
                        format: str, format_version: int, meta_file: str,
                        weights_files: Sequence[str] = (SAFETENSORS_FILE, TORCH_FILE), nested: bool = False,
                        versions: Mapping[str, str] | None = None) -> Path:
    """Write `tensors` and `meta` (JSON-ready; plus format, versions, weights file and checksum) into `root`.

    `weights_files` are the weights files this format allows: safetensors is used when it is among
    them, the payload is flat and the package is installed; otherwise `torch.save` to weights.pt.
    A weights file of the other kind left over from an earlier save is removed.
    """
    root = Path(root)
    if root.exists() and not root.is_dir():
        raise CheckpointError(f"{root} exists and is not a directory; a checkpoint is a directory")
    root.mkdir(parents=True, exist_ok=True)
    if nested:
        payload: dict[str, Any] = {group: {k: v.detach().to("cpu").contiguous() for k, v in sd.items()}
                                   for group, sd in tensors.items()}
    else:
        payload = {k: v.detach().to("cpu").contiguous() for k, v in tensors.items()}
    if not nested and SAFETENSORS_FILE in weights_files and have_safetensors():
        from safetensors.torch import save_file

        weights = root / SAFETENSORS_FILE
        save_file(payload, str(weights))
    else:
        if TORCH_FILE not in weights_files:
            raise CheckpointError(f"format {format!r} stores {list(weights_files)}, which needs the `safetensors` "
                                  "package (pip install safetensors)")
        weights = root / TORCH_FILE
        torch.save(payload, weights)
    for stale in (SAFETENSORS_FILE, TORCH_FILE):
        if stale != weights.name and (root / stale).exists():
            (root / stale).unlink()
    record = {"format": format, "format_version": format_version, **meta,
              "versions": dict(versions) if versions is not None else library_versions(),
              "weights_file": weights.name, "weights_sha256": sha256_file(weights)}
    (root / meta_file).write_text(json.dumps(record, indent=2, sort_keys=True, allow_nan=True) + "\n")
    return root


def load_checkpoint_dir(root: str | os.PathLike, *, format: str, format_version: int, kind_name: str,
                        meta_file: str, weights_files: Sequence[str] = (SAFETENSORS_FILE, TORCH_FILE),
                        nested: bool = False) -> tuple[dict[str, Any], dict[str, Any]]:
    """Read a directory written by `save_checkpoint_dir`: (meta, tensors), or a `CheckpointError`.

    `kind_name` names the checkpoint in messages, with its article ("an MLDRL checkpoint").
    """
    root = Path(root)
    if not root.exists():
        raise CheckpointError(f"no checkpoint at {root}: the directory is missing")
    if not root.is_dir():
        raise CheckpointError(f"{root} is a file; {kind_name} is a directory holding {meta_file} and weights."
                              f"{_file_hint(root)}")
    meta_path = root / meta_file
    if not meta_path.is_file():
        raise CheckpointError(f"{root} is not {kind_name}: {meta_file} is missing")
    try:
        meta = json.loads(meta_path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"{meta_path} is corrupted: not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != format:
        got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
        raise CheckpointError(f"{meta_path} is not {kind_name} (format {got!r}, expected {format!r})")
    if meta.get("format_version") != format_version:
        raise CheckpointError(f"{meta_path} has format_version {meta.get('format_version')!r}, which is not "
                              f"supported (this uavbench reads version {format_version})")
    name = meta.get("weights_file")
    if name not in weights_files:
        raise CheckpointError(f"{meta_path} names an unknown weights file {name!r} (expected one of "
                              f"{list(weights_files)})")
    weights = root / name
    if not weights.is_file():
        raise CheckpointError(f"{root} is incomplete: weights file {name} is missing")
    digest = sha256_file(weights)
    recorded = str(meta.get("weights_sha256"))
    if digest != recorded:
        raise CheckpointError(f"{weights} is corrupted: its sha256 {digest[:12]}... does not match the "
                              f"{recorded[:12]}... recorded in {meta_file}")
    try:
        if name == SAFETENSORS_FILE:
            if not have_safetensors():
                raise CheckpointError(f"{weights} needs the `safetensors` package to be read (pip install safetensors)")
            from safetensors.torch import load_file

            tensors = load_file(str(weights))
        else:
            tensors = torch.load(weights, map_location="cpu", weights_only=True)
    except CheckpointError:
        raise
    except Exception as exc:  # noqa: BLE001 - torch raises many types for bad files (UnpicklingError, ...)
        raise CheckpointError(f"{weights} could not be read as tensors: {type(exc).__name__}: {exc}") from None
    if nested:
        if not isinstance(tensors, dict) or not all(isinstance(g, str) and _is_flat(sd) for g, sd in tensors.items()):
            raise CheckpointError(f"{weights} does not hold a dict of state dicts of tensors")
    elif not _is_flat(tensors):
        raise CheckpointError(f"{weights} does not hold a flat dict of named tensors")
    return meta, tensors
