"""A sandbox's cgroup, against the kernel itself: what it caps (memory over processes, pids), what it reports
(OOM kills, the peak), and that it is gone afterwards; where no cgroup can be made, why not."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from uavbench.bench.submission.cgroup import CGROUP_ENV, PIDS_HEADROOM, make_cgroup


def _group(**kwargs):
    group, why = make_cgroup("test", **kwargs)
    if group is None:
        pytest.skip(f"no cgroup can be made here: {why}")
    return group


def _run_inside(group, code: str) -> subprocess.CompletedProcess:
    """`python -S -c code`, joined to `group` between fork and exec (as spawn_sandboxed does)."""
    def join() -> None:
        for path in group.procs_files():
            with open(path, "w") as fh:
                fh.write(str(os.getpid()))

    return subprocess.run([sys.executable, "-S", "-c", code], preexec_fn=join, capture_output=True, text=True,
                          timeout=120)


def test_disabled_cgroups_say_why(monkeypatch):
    monkeypatch.setenv(CGROUP_ENV, "off")
    assert make_cgroup("x", memory_mb=64, max_processes=4) == (None, f"disabled (${CGROUP_ENV}=off)")


def test_memory_over_several_processes_is_capped_and_the_kill_is_counted():
    group = _group(memory_mb=96, max_processes=16)
    folders = list(group.made)
    try:
        # four processes of 48 MiB each: every one alone fits, together they do not
        # each child writes its block, says so on `ready`, then holds it until `release` closes
        code = ("import os\n"
                "ready_r, ready_w = os.pipe(); release_r, release_w = os.pipe()\n"
                "kids = []\n"
                "for _ in range(4):\n"
                "    pid = os.fork()\n"
                "    if pid == 0:\n"
                "        os.close(ready_r); os.close(release_w)\n"
                "        block = b'x' * (48 << 20)\n"
                "        os.write(ready_w, b'+'); os.close(ready_w)\n"
                "        os.read(release_r, 1); os._exit(0)\n"
                "    kids.append(pid)\n"
                "os.close(ready_w); os.close(release_r)\n"
                "while os.read(ready_r, 1):\n"
                "    pass\n"
                "os.close(release_w)\n"
                "print(sum(os.WIFSIGNALED(os.waitpid(p, 0)[1]) for p in kids))\n")
        res = _run_inside(group, code)
        assert res.returncode == 0 and int(res.stdout) >= 1, (res.stdout, res.stderr)
        assert group.exceeded() and group.oom_kills() >= 1
        peak = group.peak_bytes()
        assert peak is None or peak <= 96 << 20
        assert "at most 96 MiB for all of the sandbox's processes" in group.describe()
    finally:
        assert group.remove()
    assert not any(f.exists() for f in folders)


def test_processes_are_capped_by_pids_max():
    group = _group(memory_mb=512, max_processes=4)
    if group.max_pids is None:
        group.remove()
        pytest.skip("no pids controller here")
    try:
        code = ("import os, time\n"
                "n = 0\n"
                "try:\n"
                "    for _ in range(50):\n"
                "        if os.fork() == 0:\n"
                "            os.close(1); os.close(2); time.sleep(600); os._exit(0)\n"
                "        n += 1\n"
                "except OSError as exc:\n"
                "    print(n, exc.errno)\n")
        res = _run_inside(group, code)
        forked, errno_ = map(int, res.stdout.split())
        assert forked < 4 + PIDS_HEADROOM and errno_ == 11, res.stdout  # EAGAIN: pids.max
    finally:
        assert group.remove()  # kills the sleepers first


def test_a_group_is_made_under_the_harness_own_cgroup():
    group = _group(memory_mb=64, max_processes=4)
    try:
        own = Path("/proc/self/cgroup").read_text()
        assert group.memory_dir.name.startswith("uavbench-test-")
        assert any(line.split(":", 2)[2].rstrip("/") in str(group.memory_dir.parent) for line in own.splitlines())
    finally:
        group.remove()
