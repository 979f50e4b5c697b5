"""Executors: crashes, hangs and memory hogs in their own processes; SIGKILL and resume; local == Ray."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from uavbench.bench import run_protocol

AGENTS = Path(__file__).resolve().parents[1] / "engine_agents" / "bad_agents.py"
ROOT = Path(__file__).resolve().parents[3]
TASK = "uavbench/paper-v0"


def _metrics_view(records):
    return {(r.agent_ref, r.index, r.seed): (r.status, r.metrics, r.curve, r.curve_steps_used, r.episodes,
                                             r.run_id, r.pretrain_steps_used, r.adapt_steps_used) for r in records}


def test_local_crash_hang_and_memory_are_failures_and_the_others_finish(tmp_path):
    agents = [f"{AGENTS}:AbortingAgent", f"{AGENTS}:HangingAgent", f"{AGENTS}:HungryAgent", "random"]
    # the phase limit is generous for the agents that finish (a loaded machine must not fail them);
    # the hanging one is stopped by it, whatever the load
    recs = run_protocol(agents, [TASK], tier="smoke", store=tmp_path / "r.sqlite", executor="local", workers=2,
                        timeout_s=20, memory_mb=2048, progress=False, log_dir=tmp_path / "logs")
    by = {r.agent_ref.rsplit(":", 1)[-1]: r for r in recs}
    assert by["random"].status == "ok"
    crash = by["AbortingAgent"]
    assert crash.status == "failed" and "crash: the run's process died (killed by SIGABRT)" in crash.reason
    assert "during evaluation of test task 0" in crash.reason
    hang = by["HangingAgent"]
    assert hang.status == "failed" and hang.reason.startswith("timeout: no end within 20 s during adaptation")
    hog = by["HungryAgent"]
    assert hog.status == "failed" and hog.reason.startswith("pretrain: MemoryError"), hog.reason


def test_sigkill_of_the_harness_loses_nothing_and_a_rerun_resumes(tmp_path):
    store = tmp_path / "r.sqlite"
    cmd = [sys.executable, "-m", "uavbench.cli", "run", "--tier", "smoke", "--agents", "random", "greedy-max-aoi",
           "--seeds", "0", "1", "--store", str(store), "--workers", "1", "--no-progress", "--out", str(tmp_path)]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 600  # a limit for hangs on a loaded machine, not a speed test
    count = 0
    children: list[int] = []
    while time.monotonic() < deadline and proc.poll() is None:
        if store.exists():
            try:
                count = sqlite3.connect(store).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
            except sqlite3.OperationalError:
                count = 0
        kids = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
        if kids.exists():
            children = [int(p) for p in kids.read_text().split()] or children
        if count >= 1:
            break
        time.sleep(0.05)
    assert count >= 1 and proc.poll() is None, "the first run did not finish in time"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    db = sqlite3.connect(store)
    before = dict(db.execute("SELECT run_id, created_at FROM runs").fetchall())
    assert 1 <= len(before) < 4
    time.sleep(0.5)
    for pid in children:  # the worker died with its parent (PR_SET_PDEATHSIG)
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text()
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "greedy-max-aoi" in out.stdout and "J [95% CI]" in out.stdout
    rows = db.execute("SELECT run_id, created_at, status FROM runs").fetchall()
    assert len(rows) == 4 and len({r[0] for r in rows}) == 4 and {r[2] for r in rows} == {"ok"}
    after = {r[0]: r[1] for r in rows}
    assert all(after[rid] == created for rid, created in before.items())  # finished runs were not redone


def test_local_and_ray_give_the_same_scores(tmp_path):
    os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")  # a local Ray on loopback only
    pytest.importorskip("ray")
    kw = dict(tier="smoke", seeds=[1], workers=2, timeout_s=600, progress=False)  # a limit for hangs, not a speed test
    agents = ["random", "greedy-max-aoi"]
    local = run_protocol(agents, [TASK], store=tmp_path / "local.sqlite", executor="local", **kw)
    ray_recs = run_protocol(agents, [TASK], store=tmp_path / "ray.sqlite", executor="ray", **kw)
    assert len(local) == 2 and all(r.status == "ok" for r in local + ray_recs), \
        [(r.agent_ref, r.status, r.reason) for r in local + ray_recs if r.status != "ok"]
    assert _metrics_view(local) == _metrics_view(ray_recs)
