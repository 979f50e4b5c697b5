"""The first code a sandboxed child runs: standard library only, loaded by file path before uavbench is imported.

`spawn_sandboxed` starts `python -c BOOTSTRAP JOB.json` (as root, after `setpriv` took the uid and
every capability away: bwrap.drop_argv). The bootstrap's first line reads this process's uid,
gid and capability sets from /proc/self/status (`first_status`: the record's proof that no
Python ran privileged); this module then caps the processes (RLIMIT_NPROC), makes the run
folder's sub-folders, seeds the Numba cache, takes the run folder as cwd without putting it on
sys.path, and only then imports uavbench (`child.child_main`). Nothing before that can be the agent's.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path
from typing import Any

__all__ = ["prepare", "main", "bootstrap_code", "first_status", "RUN_DIRS", "STATUS_KEYS"]

#: Folders the child makes in its run folder (HOME, TMPDIR and the caches its environment points at).
RUN_DIRS = ("home", "tmp", "tmp/mpl", "tmp/numba", "home/.cache", "home/.config")


#: The lines of /proc/self/status the first Python process of a sandbox records about itself.
STATUS_KEYS = ("Uid", "Gid", "Groups", "CapInh", "CapPrm", "CapEff", "CapBnd", "CapAmb", "NoNewPrivs", "Seccomp")


def bootstrap_code() -> str:
    """The `python -c` program: its first line reads /proc/self/status; then it loads this file by path and
    runs `main(sys.argv[1], status)`."""
    return ("status = open('/proc/self/status').read() if __import__('os').path.exists('/proc/self/status') else ''\n"
            "import sys, importlib.util as u\n"
            f"s = u.spec_from_file_location('_uavbench_sandbox_boot', {str(Path(__file__).resolve())!r})\n"
            "m = u.module_from_spec(s); s.loader.exec_module(m)\n"
            "sys.exit(m.main(sys.argv[1], status))\n")


def first_status(status: str) -> dict[str, str]:
    """The `STATUS_KEYS` lines of a /proc/self/status text, as {key: value} (whitespace collapsed)."""
    out: dict[str, str] = {}
    for line in status.splitlines():
        key, _, value = line.partition(":")
        if key in STATUS_KEYS:
            out[key] = " ".join(value.split())
    return out


def _real_dir(root: Path, rel: str | Path) -> Path:
    """`root`/`rel` as a real folder: a link left on the way (by an earlier child, in the Landlock fallback,
    where the run folder persists) is removed, so that nothing written here lands outside `root`."""
    path = root
    for part in Path(rel).parts:
        path = path / part
        if path.is_symlink() or (path.exists() and not path.is_dir()):
            path.unlink()
        path.mkdir(exist_ok=True)
    return path


def _copy_tree(src: Path, dst_root: Path, rel: str) -> None:
    """Copy the regular files under `src` into `dst_root`/`rel`, through real folders and never through a link."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_TRUNC | getattr(os, "O_NOFOLLOW", 0)
    for path in sorted(src.rglob("*")):
        if path.is_file() and not path.is_symlink():
            target_dir = _real_dir(dst_root, Path(rel) / path.parent.relative_to(src))
            target = target_dir / path.name
            if target.is_symlink():
                target.unlink()
            fd = os.open(target, flags, 0o600)
            with os.fdopen(fd, "wb") as out, open(path, "rb") as fh:
                shutil.copyfileobj(fh, out)


def prepare(job: dict[str, Any]) -> None:
    """Its process cap, its folders and its cwd, before anything of the agent's (or of uavbench) runs."""
    if job.get("max_processes"):
        import resource

        n = int(job["max_processes"])
        resource.setrlimit(resource.RLIMIT_NPROC, (n, n))
    run_dir = Path(job["run_dir"])
    for d in RUN_DIRS:
        _real_dir(run_dir, d)
    if job.get("numba_seed") and Path(job["numba_seed"]).is_dir():
        _copy_tree(Path(job["numba_seed"]), run_dir, "tmp/numba")
    sys.path[:] = [p for p in sys.path if p not in ("", ".")]  # `-c` put the cwd first: not the run folder
    os.chdir(run_dir)


def main(job_path: str, status: str = "") -> int:
    """Read the job, `prepare`, then serve the agent (`child.child_main`); `status`: the bootstrap's first
    reading of /proc/self/status, sent to the harness in the hello."""
    job = json.loads(Path(job_path).read_text(encoding="utf-8"))
    if job.get("kind") != "agent-host":
        print(f"unknown job kind {job.get('kind')!r}", file=sys.stderr)
        return 2
    job["first_status"] = first_status(status)
    prepare(job)
    from uavbench.bench.submission.child import child_main

    return child_main(job)
