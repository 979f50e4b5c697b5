"""The first code a sandboxed child runs: standard library only, loaded by file path before uavbench is imported.

`spawn_sandboxed` starts `python -c BOOTSTRAP JOB.json`; this module then (bwrap, harness root)
drops to the sandbox's own uid, caps the processes (RLIMIT_NPROC), makes the run folder's
sub-folders, seeds the Numba cache, takes the run folder as cwd without putting it on sys.path,
and only then imports uavbench (`child.child_main`). Nothing before that can be the agent's.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path
from typing import Any

__all__ = ["prepare", "main", "bootstrap_code", "RUN_DIRS"]

#: Folders the child makes in its run folder (HOME, TMPDIR and the caches its environment points at).
RUN_DIRS = ("home", "tmp", "tmp/mpl", "tmp/numba", "home/.cache", "home/.config")


def bootstrap_code() -> str:
    """The `python -c` program that loads this file by path and runs `main(sys.argv[1])`."""
    return ("import sys, importlib.util as u\n"
            f"s = u.spec_from_file_location('_uavbench_sandbox_boot', {str(Path(__file__).resolve())!r})\n"
            "m = u.module_from_spec(s); s.loader.exec_module(m)\n"
            "sys.exit(m.main(sys.argv[1]))\n")


def _drop_privileges(uid: int) -> None:
    """Become `uid` (and the gid of the same number), no supplementary groups: the capabilities go with uid 0."""
    os.setgroups([])
    os.setresgid(uid, uid, uid)
    os.setresuid(uid, uid, uid)
    if os.getuid() != uid or os.geteuid() != uid:  # pragma: no cover - the kernel refused
        raise OSError(f"could not switch to uid {uid}")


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
    """Its uid, its process cap, its folders and its cwd, before anything of the agent's (or of uavbench) runs."""
    if job.get("drop_to") is not None:
        _drop_privileges(int(job["drop_to"]))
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


def main(job_path: str) -> int:
    """Read the job, `prepare`, then serve the agent (`child.child_main`)."""
    job = json.loads(Path(job_path).read_text(encoding="utf-8"))
    if job.get("kind") != "agent-host":
        print(f"unknown job kind {job.get('kind')!r}", file=sys.stderr)
        return 2
    prepare(job)
    from uavbench.bench.submission.child import child_main

    return child_main(job)
