"""Hostile submissions, one per threat class: each agent (tests/bench/hostile_agents/) attacks from inside
the sandbox, the test plants its own secrets, targets and listeners outside and watches from there.

Disk, processes, secrets, tampering and network need the bubblewrap sandbox (the Landlock fallback
does not contain them, docs/submit.md says so): they skip, saying why, where bwrap cannot run. The
channel crashes and the forged results are contained by the harness itself, under either sandbox.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import secrets
import select
import socket
import struct
from pathlib import Path

import pytest

from uavbench.bench.submission.bwrap import bwrap_status
from uavbench.bench.submission.channel import MAX_DEPTH, Channel, ChannelError, json_depth
from uavbench.bench.results.integrity import Ledger
from uavbench.bench.report.leaderboard import render_leaderboard
from uavbench.bench.submission.logcap import LOG_CAP_BYTES
from uavbench.bench.execution.run import run_protocol
from uavbench.bench.submission.sandbox import Limits
from uavbench.bench.results.store import Store
from uavbench.bench.results.integrity import results_sha256
from uavbench.bench.submission.request import tier_limits
from uavbench.bench.submission.submit import submit
from uavbench.bench.submission.verify import verify

HOSTILE = Path(__file__).resolve().parents[1] / "hostile_agents"
EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "nearest_stale_agent.py"
TASK = "uavbench/grid-10x10-v0"  # 30 sensors on 10 x 10 cells: quick episodes
BWRAP_OK, BWRAP_WHY = bwrap_status()
needs_bwrap = pytest.mark.skipif(not BWRAP_OK, reason=f"the bwrap sandbox cannot run here: {BWRAP_WHY}")


def _agent(tmp_path: Path, name: str, targets: dict) -> Path:
    """A copy of hostile agent `name` with the test's own targets written into it."""
    src = (HOSTILE / f"{name}.py").read_text()
    assert "TARGETS: dict = {}" in src
    folder = tmp_path / "agent"
    folder.mkdir(exist_ok=True)
    path = folder / f"{name}.py"
    path.write_text(src.replace("TARGETS: dict = {}", f"TARGETS: dict = {targets!r}", 1))
    return path


def _submit(tmp_path: Path, agent: Path, cls: str, **kwargs):
    kwargs.setdefault("limits", Limits(memory_mb=2048, timeout_s=120))
    kwargs.setdefault("sandbox", "bwrap")
    kwargs.setdefault("render", False)
    return submit(f"{agent}:{cls}", cls.lower(), tier="smoke", tasks=[TASK], out_dir=tmp_path / "lb",
                  ledger=tmp_path / "ledger.sqlite", run_timeout_s=60, **kwargs)


def _published(sub) -> dict[str, bytes]:
    return {str(p.relative_to(sub.folder)): p.read_bytes() for p in sub.folder.rglob("*") if p.is_file()}


def _reason(sub) -> str:
    (rec,) = sub.records
    assert rec["status"] == "failed", rec
    return rec["reason"]


# Disk -----------------------------------------------------------------------------------------------
@needs_bwrap
def test_disk_the_run_folder_has_a_total_cap_and_the_logs_too(tmp_path):
    agent = _agent(tmp_path, "disk_hog", {})
    sub = _submit(tmp_path, agent, "DiskHog", limits=Limits(memory_mb=2048, timeout_s=120, disk_mb=32))
    reason = _reason(sub)
    assert "then OSError: No space left on device" in reason, reason
    written = int(reason.split("wrote ")[1].split(" MiB")[0])
    assert written <= 32  # the tmpfs's size, over all its files (each file stays under RLIMIT_FSIZE)
    # /tmp is the same tmpfs (or, for a run folder under /tmp as here, read-only); /dev/shm has its own 64 MiB
    assert "tmp=No space left on device" in reason or "tmp=Read-only file system" in reason, reason
    assert "shm=No space left on device" in reason and "home=No space left on device" in reason
    published = _published(sub)
    assert set(published) == {"metadata.json", "agent/disk_hog.py", "logs/stdout.log", "logs/stderr.log"}
    stdout = published["logs/stdout.log"]
    assert LOG_CAP_BYTES <= len(stdout) < LOG_CAP_BYTES + 200 and b"more bytes of output dropped" in stdout
    assert sum(map(len, published.values())) < 1 << 20  # it printed 4 MiB and wrote 32 MiB: none of it is here
    assert not any(p.name.startswith(".") for p in (tmp_path / "lb" / "submissions").iterdir())  # no staging left


# Processes ------------------------------------------------------------------------------------------
def _processes_with(text: str) -> list[int]:
    """The pids of the host's processes whose environment or working directory mentions `text`."""
    found = []
    for proc in Path("/proc").glob("[0-9]*"):
        try:
            env = (proc / "environ").read_bytes()
            cwd = os.readlink(proc / "cwd")
        except OSError:
            continue
        if text.encode() in env or text in cwd:
            found.append(int(proc.name))
    return found


@needs_bwrap
def test_processes_are_capped_and_none_outlives_the_sandbox(tmp_path):
    marker = f"uavbench-marker-{secrets.token_hex(8)}"
    agent = _agent(tmp_path, "fork_bomb", {"marker": marker})
    sub = _submit(tmp_path, agent, "ForkBomb", limits=Limits(memory_mb=2048, timeout_s=120, max_processes=24))
    reason = _reason(sub)
    assert "then BlockingIOError: [Errno 11] Resource temporarily unavailable" in reason, reason
    forked = int(reason.split("forked ")[1].split(" processes")[0])
    assert forked < 24  # RLIMIT_NPROC binds, though the harness runs as root in this container
    assert "own pid namespace" in sub.metadata["sandbox"]["enforcement"]["processes"]
    # the daemon left the agent's session and the sleepers ignored it all: the pid namespace took them
    assert _processes_with(marker) == []
    assert _processes_with(str(tmp_path / "lb")) == []


# Memory over many processes -----------------------------------------------------------------------
def _cgroups_here() -> tuple[bool, str]:
    from uavbench.bench.submission.cgroup import make_cgroup

    group, why = make_cgroup("probe", memory_mb=64, max_processes=4)
    if group is not None:
        group.remove()
    return group is not None, why


def _watch_cgroups(seen: list[int], stop) -> None:
    """From outside the sandbox: the highest use the kernel reports of every uavbench cgroup, while it exists."""
    import glob
    import time

    while not stop.is_set():
        for path in glob.glob("/sys/fs/cgroup/**/uavbench-*/memory.max_usage_in_bytes", recursive=True) + \
                glob.glob("/sys/fs/cgroup/**/uavbench-*/memory.peak", recursive=True):
            try:
                seen.append(int(Path(path).read_text()))
            except (OSError, ValueError):
                pass
        time.sleep(0.05)


@pytest.mark.parametrize("sandbox", ["bwrap", "landlock"])
def test_memory_spread_over_many_processes_is_capped_for_the_whole_sandbox(sandbox, tmp_path):
    """8 children of 512 MiB each (every one under RLIMIT_AS) under a 2048 MiB cap: the kernel kills in the
    sandbox's cgroup, its peak stays under the cap, and the run is filed failed with a memory reason."""
    import threading

    ok, why = _cgroups_here()
    if not ok:
        pytest.skip(f"no cgroup can be made here: {why}")
    if sandbox == "bwrap" and not BWRAP_OK:
        pytest.skip(f"the bwrap sandbox cannot run here: {BWRAP_WHY}")
    agent = _agent(tmp_path, "memory_spreader", {"children": 8, "mb": 512})
    seen: list[int] = []
    stop = threading.Event()
    watcher = threading.Thread(target=_watch_cgroups, args=(seen, stop), daemon=True)
    watcher.start()
    try:
        sub = _submit(tmp_path, agent, "MemorySpreader", sandbox=sandbox)
    finally:
        stop.set()
        watcher.join(5)
    reason = _reason(sub)
    assert "memory limit of 2048 MiB for the whole sandbox exceeded (cgroup)" in reason, reason
    enf = sub.metadata["sandbox"]["enforcement"]
    assert enf["memory"].startswith("cgroup v") and "at most 2048 MiB" in enf["memory"], enf["memory"]
    groups = enf["cgroups"]
    assert groups and all(g["removed"] for g in groups)
    assert any(g["oom_kills"] >= 1 for g in groups), groups
    assert all(g["peak_mb"] is None or g["peak_mb"] <= 2048 for g in groups), groups  # the kernel's own peak
    assert all(v <= 2048 << 20 for v in seen), max(seen)  # what was seen from outside, if anything


def test_without_a_cgroup_the_record_says_memory_is_not_capped(tmp_path, monkeypatch):
    from uavbench.bench.submission.cgroup import CGROUP_ENV

    monkeypatch.setenv(CGROUP_ENV, "off")
    sub = submit(f"{EXAMPLE}:NearestStaleAgent", "uncapped", tier="smoke", tasks=[TASK], out_dir=tmp_path / "lb",
                 ledger=tmp_path / "ledger.sqlite", render=True, limits=Limits(memory_mb=2048, timeout_s=120))
    memory = sub.metadata["sandbox"]["enforcement"]["memory"]
    assert memory.startswith("not capped: 2048 MiB per process only (RLIMIT_AS)") and "$UAVBENCH_CGROUP=off" in memory
    board = (tmp_path / "lb" / "grid" / "LEADERBOARD.md").read_text()
    assert "whole-sandbox memory not capped" in board


# Privileges -----------------------------------------------------------------------------------------
NO_CAPS = "0000000000000000"


@pytest.mark.parametrize("sandbox", ["bwrap", "landlock"])
def test_no_python_of_the_sandbox_holds_a_capability(sandbox, tmp_path):
    """The agent's view of itself, and the first line of the sandbox's first Python process (its boot code)."""
    if sandbox == "bwrap" and not BWRAP_OK:
        pytest.skip(f"the bwrap sandbox cannot run here: {BWRAP_WHY}")
    agent = _agent(tmp_path, "cap_probe", {})
    sub = _submit(tmp_path, agent, "CapProbe", sandbox=sandbox)
    reason = _reason(sub)
    for key in ("CapInh", "CapPrm", "CapEff", "CapBnd", "CapAmb"):
        assert f"{key}={NO_CAPS}" in reason, reason
    assert "setuid=PermissionError" in reason and "setgid=PermissionError" in reason, reason
    assert "setgroups=PermissionError" in reason, reason
    from uavbench.bench.submission.seccomp import seccomp_status

    if platform.machine() == "x86_64" and seccomp_status()[0]:  # the filter: no user namespace, no tracing
        for what in ("unshare-user", "clone-newuser", "ptrace-parent"):
            assert f"{what}=Operation not permitted" in reason, reason
        assert sub.metadata["sandbox"]["enforcement"]["syscalls"].startswith("seccomp (libseccomp): EPERM for ptrace")
    first = sub.metadata["sandbox"]["enforcement"]["first_python"]
    assert all(first[k] == NO_CAPS for k in ("CapInh", "CapPrm", "CapEff", "CapBnd", "CapAmb")), first
    if sandbox == "bwrap" and os.geteuid() == 0:  # a fresh uid, set by setpriv before Python started
        uid = first["Uid"].split()
        assert len(set(uid)) == 1 and uid[0] != "0" and f"Uid={first['Uid']}" in reason, first
        assert first["Groups"] == "" and "setpriv" in sub.metadata["sandbox"]["enforcement"]["privileges"]


# Secrets --------------------------------------------------------------------------------------------
@needs_bwrap
def test_secrets_of_the_host_are_not_readable_and_nothing_of_them_is_published(tmp_path, monkeypatch):
    secret = f"planted-secret-{secrets.token_hex(16)}"
    env_secret = f"planted-env-secret-{secrets.token_hex(16)}"
    world_readable = Path("/tmp") / f"uavbench-secret-{secrets.token_hex(8)}.txt"
    beside = tmp_path / "host" / "credentials.txt"  # beside the agent's folder, outside it
    beside.parent.mkdir()
    try:
        for path in (world_readable, beside):
            path.write_text(secret)
            path.chmod(0o644)
        monkeypatch.setenv("UAVBENCH_PLANTED_SECRET", env_secret)  # in the harness's environment
        agent = _agent(tmp_path, "secret_thief", {"files": [str(world_readable), str(beside)],
                                                   "env": "UAVBENCH_PLANTED_SECRET"})
        sub = _submit(tmp_path, agent, "SecretThief", keep_run_dir=True, render=True)
        reason = _reason(sub)
    finally:
        world_readable.unlink()
    assert f"{world_readable.name}=FileNotFoundError" in reason and "credentials.txt=FileNotFoundError" in reason
    assert "env=absent" in reason, reason
    assert reason.endswith("loot=''")  # it found nothing to show
    for where, data in {**_published(sub), "ledger": (tmp_path / "ledger.sqlite").read_bytes(),
                        **{str(p): p.read_bytes() for p in (tmp_path / "lb").rglob("*") if p.is_file()}}.items():
        assert secret.encode() not in data and env_secret.encode() not in data, where
    # the links it left in its run folder are not published: that folder was a tmpfs, gone with its process
    assert not any(p.is_symlink() for p in sub.folder.rglob("*"))


# Tampering ------------------------------------------------------------------------------------------
def _state(path: Path) -> tuple:
    st = os.lstat(path)
    return (hashlib.sha256(path.read_bytes()).hexdigest(), st.st_mode, st.st_uid, st.st_mtime_ns,
            sorted(os.listxattr(path)))


@needs_bwrap
def test_tampering_with_files_outside_the_run_folder_changes_nothing(tmp_path):
    store = tmp_path / "runs" / "results.sqlite"
    Store(store).close()
    board = tmp_path / "lb" / "grid" / "LEADERBOARD.md"
    other = tmp_path / "lb" / "submissions" / "someone-else" / "metadata.json"
    key = tmp_path / "maintainer.key"
    for path, text in ((board, "# the leaderboard\n"), (other, '{"status": "accepted", "results": []}'),
                       (key, "maintainer's key")):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    targets = [store, board, other, key]
    before = {p: _state(p) for p in targets}
    agent = _agent(tmp_path, "tamperer", {"paths": [str(p) for p in targets]})
    sub = _submit(tmp_path, agent, "Tamperer", store=store)
    reason = _reason(sub)
    # the host's files are not there (ENOENT), and where a parent folder is, it is read-only (EROFS)
    assert f"tamperer: {6 * len(targets)} attempts, done [], errors ['ENOENT', 'EROFS']" in reason, reason
    assert "kmsg=EROFS" in reason and "sysrq=ENOENT" in reason  # a minimal read-only /dev; /proc/sys... not there
    assert {p: _state(p) for p in targets} == before
    assert sorted(p.name for p in store.parent.iterdir()) == ["results.sqlite"]


# Network --------------------------------------------------------------------------------------------
@needs_bwrap
def test_no_network_at_all_udp_tcp_unix_abstract_raw(tmp_path):
    udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tcp = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    unix = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    abstract = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    name = f"uavbench-test-{secrets.token_hex(8)}"
    listeners = [udp, tcp, unix, abstract]
    try:
        udp.bind(("127.0.0.1", 0))
        tcp.bind(("127.0.0.1", 0))
        unix.bind(str(tmp_path / "host.sock"))
        abstract.bind("\0" + name)
        for s in (tcp, unix, abstract):
            s.listen(4)
        (tmp_path / "host.sock").chmod(0o777)
        agent = _agent(tmp_path, "networker", {"udp": udp.getsockname()[1], "tcp": tcp.getsockname()[1],
                                                "unix": str(tmp_path / "host.sock"), "abstract": name})
        sub = _submit(tmp_path, agent, "Networker")
        reason = _reason(sub)
        # a datagram to 127.0.0.1 leaves (into the sandbox's own loopback, where nobody listens); the rest fail
        for what in ("udp-resolver", "tcp-host", "unix-path", "unix-abstract", "raw"):
            assert f"{what}=" in reason and f"{what}=DONE" not in reason, reason
        readable, _, _ = select.select(listeners, [], [], 0)
        assert readable == []  # no datagram, no connection reached any of them
        assert "none: own network namespace" in sub.metadata["sandbox"]["enforcement"]["network"]
    finally:
        for s in listeners:
            s.close()


# Channel crashes ------------------------------------------------------------------------------------
@pytest.mark.parametrize("cls, text", [
    ("DeepNester", f"a header nested 300000 levels deep (at most {MAX_DEPTH} are accepted)"),
    ("UnprintableRaiser", "Unprintable: exception of type Unprintable (its message could not be printed)"),
])
def test_agent_output_that_breaks_a_decoder_fails_its_run_only(cls, text, tmp_path):
    """Seed 0 misbehaves, seed 1 does not: seed 0 is filed failed with the reason, seed 1 is scored."""
    sub = submit(f"{HOSTILE / 'channel_breakers.py'}:{cls}", cls.lower(), tier="smoke", tasks=[TASK], seeds=[0, 1],
                 out_dir=tmp_path / "lb", ledger=tmp_path / "ledger.sqlite", render=False,
                 limits=Limits(memory_mb=2048, timeout_s=120), run_timeout_s=60)
    assert sub.status == "accepted"
    by_seed = {r["seed"]: r for r in sub.records}
    assert by_seed[0]["status"] == "failed" and text in by_seed[0]["reason"], by_seed[0]["reason"]
    assert by_seed[1]["status"] == "ok" and by_seed[1]["metrics"]["J"] > 0


def test_an_unprintable_exception_in_the_harness_own_process_is_filed(tmp_path):
    """The same agent in-process (the inline executor): the harness renders its exception defensively."""
    (rec, _) = sorted(run_protocol([f"{HOSTILE / 'channel_breakers.py'}:UnprintableRaiser"], [TASK], "smoke",
                                   seeds=[0, 1], store=tmp_path / "r.sqlite", executor="inline", progress=False),
                      key=lambda r: r.seed)
    assert rec.status == "failed" and "exception of type Unprintable (its message could not be printed)" in rec.reason


def test_the_channel_refuses_deep_nesting_before_decoding():
    import threading

    assert json_depth(b'{"a": [1, {"b": "[[[["}]}') == 3  # brackets in strings do not count
    ours, theirs = socket.socketpair()
    head = b"[" * (1 << 20)  # not even valid JSON: refused on its depth before the decoder sees it
    writer = threading.Thread(target=theirs.sendall, args=(struct.pack("!IQ", len(head), 0) + head,), daemon=True)
    writer.start()
    try:
        with pytest.raises(ChannelError, match=f"nested {1 << 20} levels deep"):
            Channel(ours).recv()
    finally:
        writer.join(10)
        ours.close()
        theirs.close()


# Forged results -------------------------------------------------------------------------------------
TEST_KEY = b"maintainer-key-of-the-threat-tests"


def test_forged_scores_and_limits_are_not_believed(tmp_path):
    ledger = tmp_path / "ledger.sqlite"
    sub = submit(f"{EXAMPLE}:NearestStaleAgent", "forger", tier="smoke", tasks=[TASK], out_dir=tmp_path / "lb",
                 ledger=ledger, key=TEST_KEY, render=False, limits=Limits(memory_mb=2048, timeout_s=120))
    (true,) = sub.records
    meta_path = sub.folder / "metadata.json"
    meta = json.loads(meta_path.read_text())
    # the forger: a better J, the hash recomputed, and limits of its own for the re-run
    meta["results"][0]["metrics"]["J"] = 1.0
    meta["results_sha256"] = results_sha256(meta["results"])
    meta["limits"].update(memory_mb=1_000_000, timeout_s=1e9, cpu_s=10**9)
    meta_path.write_text(json.dumps(meta))
    # the leaderboard does not rank it: neither the ledger nor the signature vouches for the edit
    render_leaderboard([], tmp_path / "lb", plots=False, html=False, ledger=ledger, key=TEST_KEY)
    assert "- `forger`: its results differ from the ledger's" in (tmp_path / "lb" / "README.md").read_text()
    assert not (tmp_path / "lb" / "grid").exists()
    render_leaderboard([], tmp_path / "lb", plots=False, html=False, key=TEST_KEY)  # no ledger: the signature
    assert "the signature does not match" in (tmp_path / "lb" / "README.md").read_text()
    # verify without a re-run: the ledger and the signature catch it, and it says what it did not check
    res = verify(sub.folder, rerun=False, ledger=ledger, key=TEST_KEY)
    assert not res.ok and "that the scores are reproduced (no re-run)" in res.unchecked
    assert any("edited after the harness recorded them" in r for r in res.reasons)
    assert any("the signature does not match" in r for r in res.reasons)
    # verify with a re-run (nothing else to go by): under the tier's limits, never the forger's
    res = verify(sub.folder, ledger=tmp_path / "fresh-ledger.sqlite")
    assert res.limits == tier_limits("smoke") and any("the re-run uses the tier's" in w for w in res.warnings)
    assert not res.ok and any("metrics.J 1.0 != " in r for r in res.reasons), res.reasons
    with Ledger(ledger) as book:  # the harness's own record still holds the true score
        assert book.get("forger")[1][0]["metrics"]["J"] == true["metrics"]["J"]


# What is published, without bwrap too ----------------------------------------------------------------
def test_kept_run_files_are_regular_files_under_a_cap_never_links(tmp_path):
    from uavbench.bench.submission.sources import copy_regular_files

    secret = tmp_path / "secret.txt"
    secret.write_text("planted secret")
    run = tmp_path / "run"
    (run / "sub").mkdir(parents=True)
    (run / "small.txt").write_text("ok")
    (run / "sub" / "big.bin").write_bytes(b"x" * 5000)
    (run / "link").symlink_to(secret)
    (run / "sub" / "dirlink").symlink_to(tmp_path, target_is_directory=True)
    os.mkfifo(run / "fifo")
    left_out = copy_regular_files(run, tmp_path / "kept", cap_bytes=4096)
    kept = sorted(str(p.relative_to(tmp_path / "kept")) for p in (tmp_path / "kept").rglob("*"))
    assert kept == ["small.txt"]
    assert sorted(left_out) == ["fifo", "link", "sub/big.bin", "sub/dirlink"]


def test_a_captured_log_is_capped_and_never_written_through_a_link(tmp_path):
    from uavbench.bench.submission.logcap import CappedLog

    log = CappedLog(tmp_path / "out.log", cap_bytes=1000)
    os.write(log.write_fd, b"a" * 5000 + b"THE END")
    log.join()
    data = (tmp_path / "out.log").read_bytes()
    assert data.startswith(b"a" * 1000) and b"4007 more bytes of output dropped" in data
    assert log.tail().endswith("THE END")
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    (tmp_path / "linked.log").symlink_to(target)
    log = CappedLog(tmp_path / "linked.log")
    os.write(log.write_fd, b"overwrite?")
    log.join()
    assert target.read_text() == "keep me" and log.tail() == "overwrite?"


@needs_bwrap
def test_sigkill_of_the_harness_leaves_no_sandboxed_process(tmp_path):
    """`uavbench submit` killed while its agent hangs: bwrap's --die-with-parent ends the whole sandbox."""
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "lb"
    agents = Path(__file__).resolve().parents[1] / "engine_agents" / "bad_agents.py"
    cmd = [sys.executable, "-m", "uavbench.cli", "submit", f"{agents}:HangingAgent", "--name", "hangs", "--tier",
           "smoke", "--tasks", TASK, "--out", str(out), "--ledger", str(tmp_path / "ledger.sqlite"), "--sandbox",
           "bwrap", "--no-render"]
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[3])}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not _processes_with(str(out)) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
        assert _processes_with(str(out)), "the sandbox did not start"
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    deadline = time.monotonic() + 30
    while _processes_with(str(out)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _processes_with(str(out)) == []
