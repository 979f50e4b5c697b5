"""The sandboxed child's side once `sandbox_boot.prepare` ran: restrict it, then serve the agent.

Imported only inside the child (by `sandbox_boot.main`); the harness side is sandbox.py.
"""

from __future__ import annotations

import json
import socket
import sys
from pathlib import Path
from typing import Any

from ..execution.worker import die_with_parent
from .landlock import restrict_writes

__all__ = ["child_main"]


def child_main(job: dict[str, Any] | str) -> int:
    """The child, once `sandbox_boot.prepare` ran: (landlock) die with the harness; apply Landlock; put the
    agent's folders on sys.path; then serve the agent on the inherited socket.

    A job is {"kind": "agent-host", "fd", "run_dir", "landlock", "parent_pid", "extra_paths", ...}
    (`spawn_sandboxed`), or the path of its JSON file. Nothing of the agent's is imported before
    the restriction is in place, and its folders are not on the path before then (they could
    shadow the standard library).
    """
    if not isinstance(job, dict):
        job = json.loads(Path(job).read_text(encoding="utf-8"))
    sock = socket.socket(fileno=int(job["fd"]))
    if job.get("parent_pid") is not None:  # bwrap's --die-with-parent does this in its sandbox
        die_with_parent(int(job["parent_pid"]))
    try:
        if job.get("landlock", True):
            enforcement = restrict_writes([job["run_dir"]])
        else:
            enforcement = {"landlock_abi": 0, "writes": "not restricted (disabled)"}
    except OSError as exc:
        enforcement = {"landlock_abi": 0, "writes": f"not restricted (Landlock failed: {exc})"}
    if job.get("seccomp"):  # the Landlock fallback: the filter bwrap would load (seccomp.py); fails closed
        from .seccomp import load_here

        load_here()
    if isinstance(job.get("first_status"), dict):  # the sandbox's first Python process, at its first line
        enforcement["first_python"] = job["first_status"]
    sys.path[:0] = [p for p in job.get("extra_paths", []) if p not in sys.path]
    from .agent_server import serve
    from .channel import Channel

    return serve(Channel(sock), enforcement)
