"""Load any saved reference agent from its checkpoint folder, whatever kind wrote it.

`load_saved_agent(folder)` recognises the folder by its metadata file: `native.json` (the native
trainer's agents), `mldrl.json` (MLDRL), `router.json` (the learned router), `agent.json` (the SB3 baselines) or `benchmarl.json` (a
BenchMARL-trained policy, `uavbench.interop.benchmarl_task.save_policy`; needs the interop extra).
A folder that holds none of them, or a damaged checkpoint, is a `CheckpointError` saying so.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .base import Agent

__all__ = ["load_saved_agent", "saved_agent_kind", "CHECKPOINT_KINDS"]

#: metadata file -> the kind of agent that writes it.
CHECKPOINT_KINDS: dict[str, str] = {"native.json": "native", "mldrl.json": "mldrl", "router.json": "router",
                                    "agent.json": "sb3", "benchmarl.json": "benchmarl"}


def _error(message: str) -> Exception:
    from .checkpoint import CheckpointError

    return CheckpointError(message)


def saved_agent_kind(folder: str | Path) -> str:
    """"native", "mldrl", "router", "sb3" or "benchmarl": which kind of checkpoint `folder` is (a CheckpointError if none)."""
    root = Path(folder)
    if not root.exists():
        raise _error(f"no checkpoint at {root}: the folder does not exist")
    if not root.is_dir():
        raise _error(f"{root} is a file; a checkpoint is a folder (e.g. leaderboards/paper/checkpoints/"
                     "<tier>/<variant>/<agent>/seed0)")
    for meta_file, kind in CHECKPOINT_KINDS.items():
        if (root / meta_file).is_file():
            return kind
    found = ", ".join(sorted(p.name for p in root.iterdir())[:6]) or "nothing"
    raise _error(f"{root} is not a uavbench checkpoint: it has none of {', '.join(CHECKPOINT_KINDS)} "
                 f"(it holds {found})")


def load_saved_agent(folder: str | Path, **changes: Any) -> Agent:
    """The agent saved in `folder`, ready to act (and to adapt further); `changes` go to the native loader."""
    kind = saved_agent_kind(folder)
    if kind == "native":
        if _meta_field(folder, "native.json", "agent") == "mldrl-cell":  # its own loader (meta-parameters)
            from .native.meta_agent import MLDRLCellAgent

            return MLDRLCellAgent.load(folder, **changes)
        from .native.agent import NativeAgent

        return NativeAgent.load(folder, **changes)
    if kind == "mldrl":
        from .mldrl import MLDRLAgent

        return MLDRLAgent.load(folder)
    if kind == "router":
        from .router.agent import RouterAgent

        return RouterAgent.from_checkpoint(folder)
    if kind == "benchmarl":
        from ..interop.benchmarl_task import load_policy

        return load_policy(folder)
    if str(_meta_field(folder, "agent.json", "agent") or "").startswith("benchmarl-"):  # BenchMARLAgent (interop)
        from ..interop.benchmarl_agent import BenchMARLAgent

        return BenchMARLAgent.from_checkpoint(folder)
    if _meta_field(folder, "agent.json", "agent") == "sb3-maskppo":  # sb3-contrib's MaskablePPO on cell actions
        from .maskppo.agent import MaskPPOAgent

        return MaskPPOAgent.from_checkpoint(folder)
    if _meta_field(folder, "agent.json", "fleet"):
        from .sb3.shared import SharedPPOAgent

        return SharedPPOAgent.from_checkpoint(folder)
    from .sb3.agent import SB3Agent

    return SB3Agent.from_checkpoint(folder)  # its loader refuses a damaged agent.json with a CheckpointError


def _meta_field(folder: str | Path, meta_file: str, key: str) -> Any:
    """`key` of the checkpoint's metadata file, None where it cannot be read (the kind's loader then says why)."""
    try:
        meta = json.loads((Path(folder) / meta_file).read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return meta.get(key) if isinstance(meta, dict) else None
