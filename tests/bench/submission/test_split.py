"""The split protocol: the agent in a sandboxed process, every evaluation and score in the harness's.

Scores are bit-identical to the in-process path; an agent that forges its scores in its own
process gets its true score; bad actions, dead processes and broken channels fail the cell
with a reason that names them."""

from __future__ import annotations

import socket
import struct
from pathlib import Path

import numpy as np
import pytest

from uavbench.bench.submission.channel import Channel, ChannelError, Opaque
from uavbench.bench.execution.run import run_protocol
from uavbench.bench.submission.remote import checked_actions
from uavbench.bench.submission.sandbox import Limits, harness_dir
from uavbench.bench.submission.split import run_split
from uavbench.core.dynamics import BatchedSim
from uavbench.tasks import make_task

ROOT = Path(__file__).resolve().parents[3]
EXAMPLE = f"{ROOT / 'examples' / 'nearest_stale_agent.py'}:NearestStaleAgent"
AGENTS = Path(__file__).resolve().parents[1] / "engine_agents" / "split_agents.py"
TASK = "uavbench/grid-10x10-v0"  # 30 sensors on 10 x 10 cells: quick episodes
#: The record fields that make a score: identical on both paths.
SCORED = ("status", "reason", "privileged", "metrics", "curve", "curve_steps_used", "episodes",
          "pretrain_steps_used", "adapt_steps_used", "eval_seed", "budgets")


def _split(ref: str, tmp_path: Path, **kwargs) -> list[dict]:
    run = run_split(ref, [TASK], "smoke", run_dir=tmp_path / "run", limits=Limits(memory_mb=2048, timeout_s=120),
                    run_timeout_s=60, **kwargs)
    assert run.load_error is None, run.load_error
    return run.records


def _in_process(ref: str, tmp_path: Path, executor: str = "inline", **kwargs) -> list[dict]:
    records = run_protocol([ref], [TASK], "smoke", store=tmp_path / "ref.sqlite", executor=executor, progress=False,
                           **kwargs)
    return [r.to_dict() for r in records]


@pytest.mark.parametrize("ref", ["greedy-max-aoi", EXAMPLE, f"{AGENTS}:LearningAgent"],
                         ids=["greedy-max-aoi", "nearest-stale", "learning"])
def test_split_scores_are_bit_identical_to_in_process(ref, tmp_path):
    (split,) = _split(ref, tmp_path)
    (local,) = _in_process(ref, tmp_path)
    assert split["status"] == "ok", split["reason"]
    assert {k: split[k] for k in SCORED} == {k: local[k] for k in SCORED}
    assert split["run_id"] == local["run_id"]  # same reference, same source: the same cell
    if "Learning" in ref:
        assert split["pretrain_steps_used"] > 0 and split["curve_steps_used"][-1] > 0


def test_a_forging_agent_gets_its_true_score(tmp_path, monkeypatch):
    """It patches the harness's score, store and evaluation and writes fake result files in its own
    process: in-process that forges the record, split it changes nothing."""
    monkeypatch.chdir(tmp_path)  # where the in-process run's forger writes its fake files
    (forged,) = _in_process(f"{AGENTS}:ForgingAgent", tmp_path / "a", executor="local")  # its own worker process
    assert forged["status"] == "ok" and forged["metrics"]["J"] == 1.0  # the gap the split path closes
    (split,) = _split(f"{AGENTS}:ForgingAgent", tmp_path / "b")
    (honest,) = _in_process(f"{AGENTS}:HonestAgent", tmp_path / "c")
    assert split["status"] == "ok" and split["metrics"]["J"] > 1000
    assert {k: split[k] for k in SCORED} == {k: honest[k] for k in SCORED}
    # it did write its fake report (in its run folder: with bwrap a tmpfs gone with its process), to no effect
    assert "forger: wrote result.json" in (harness_dir(tmp_path / "b" / "run") / "stdout.log").read_text()


@pytest.mark.parametrize("kind, status, text", [
    ("NoneAgent", "failed", "evaluation (zero-shot): ValueError: actions must have shape (B, K) = (2, 1), got ()"),
    ("HugeReplyAgent", "failed", "protocol: the agent's process sent a bad message: a message of 24000000 bytes"),
    ("SimPeekingAgent", "failed", "AttributeError: 'NoneType' object has no attribute 'gen_time'"),  # no simulator at all
])
def test_bad_replies_during_the_harness_evaluation(kind, status, text, tmp_path):
    (rec,) = _split(f"{AGENTS}:{kind}", tmp_path)
    assert rec["status"] == status and text in rec["reason"], rec["reason"]
    assert rec["metrics"]["J"] is None and rec["curve"] == []


def test_a_process_that_dies_mid_evaluation_fails_its_cell_only(tmp_path):
    """The first process exits in the zero-shot evaluation of test task 0; the job's other test task
    runs in a new process (pre-trained again) and is scored."""
    first, second = _split(f"{AGENTS}:ExitOnceAgent", tmp_path, indices=[0, 1])
    assert first["index"] == 0 and first["status"] == "failed"
    assert first["reason"].startswith("crash: the agent's process died (exit code 3)")
    assert first["reason"].endswith("during evaluation of test task 0")
    assert second["index"] == 1 and second["status"] == "ok"


def test_a_load_error_is_reported_without_records(tmp_path):
    run = run_split(f"{AGENTS}:NoSuchAgent", [TASK], "smoke", run_dir=tmp_path / "run", limits=Limits(timeout_s=60),
                    run_timeout_s=30)
    assert run.records == [] and run.load_error is not None
    assert "has no attribute 'NoSuchAgent'" in run.load_error["message"]


# the channel and the action check, without processes ------------------------------------------------
def _frame(header: bytes, payload: bytes = b"") -> bytes:
    return struct.pack("!IQ", len(header), len(payload)) + header + payload


@pytest.mark.parametrize("header, payload, text", [
    (b"[1, 2]", b"", "not a JSON object"),
    (b"{not json", b"", "not JSON"),
    (b'{"arrays": [{"name": "a", "dtype": "|O", "shape": [1], "nbytes": 8}]}', b"x" * 8, "not numeric"),
    (b'{"arrays": [{"name": "a", "dtype": "<i8", "shape": [2], "nbytes": 8}]}', b"x" * 8, "does not match"),
    (b'{"arrays": [{"name": "a", "dtype": "<i8", "shape": [-1], "nbytes": 8}]}', b"x" * 8, "ints >= 0"),
    (b'{"arrays": [{"name": "a", "dtype": "<i8", "shape": [1], "nbytes": 8}]}', b"x" * 16, "longer than"),
])
def test_the_channel_refuses_malformed_frames(header, payload, text):
    ours, theirs = socket.socketpair()
    theirs.sendall(_frame(header, payload))
    with pytest.raises(ChannelError, match=text):
        Channel(ours, max_payload_bytes=1024).recv()
    theirs.sendall(_frame(b"{}", b"x" * 2048))
    with pytest.raises(ChannelError, match="larger than the 1024 accepted"):
        Channel(ours, max_payload_bytes=1024).recv()


def test_actions_are_checked_like_the_simulator_checks_them():
    task = make_task(TASK, "test", 0)
    sim = BatchedSim([task.after] * 2, task.params)
    sim.reset()
    sim.step(checked_actions(np.array([[3], [0]], dtype=np.int32), (2, 1)))
    for bad, err, text in [
        (Opaque("object", (2, 1)), TypeError, "got dtype object"),
        (Opaque("<U1", (3,)), ValueError, r"got \(3,\)"),
        (np.full((2, 1), np.nan), ValueError, "is NaN"),
        (np.full((2, 1), 7), ValueError, "must be in 0..3, got 7"),
        (np.zeros((2, 1)), TypeError, "got dtype float64"),
        (None, ValueError, "sent no actions"),
    ]:
        with pytest.raises(err, match=text):
            sim.step(checked_actions(bad, (2, 1)))  # the harness's check, then the simulator's
