"""Third-party submissions: submit then verify the example agent (smoke tier); every kind of bad
submission is rejected or recorded as failed with its reason, and the reference store is only read."""

from __future__ import annotations

import hashlib
import json
import textwrap
from pathlib import Path

import pytest

from uavbench.bench.execution.run import run_protocol
from uavbench.bench.submission.landlock import landlock_abi
from uavbench.bench.submission.sandbox import Limits
from uavbench.bench.results.store import Store
from uavbench.bench.results.integrity import results_sha256
from uavbench.bench.submission.submit import submit
from uavbench.bench.submission.verify import verify
from uavbench.cli import main

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "nearest_stale_agent.py"
TASK = "uavbench/grid-10x10-v0"  # 30 sensors on 10 x 10 cells: quick episodes


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A reference store with two runs, and a leaderboard folder rendered from it."""
    root = tmp_path_factory.mktemp("reference")
    store = root / "results.sqlite"
    run_protocol(["random", "greedy-max-aoi"], [TASK], "smoke", store=store, executor="inline", progress=False)
    return root, store


def _store_state(store: Path) -> str:
    with Store(store) as s:
        return json.dumps([r.to_dict() for r in s.records()], sort_keys=True)


def test_submit_then_verify_the_example(reference, tmp_path, capsys):
    root, store = reference
    before = _store_state(store)
    out = tmp_path / "leaderboards"
    rc = main(["submit", f"{EXAMPLE}:NearestStaleAgent", "--name", "nearest-stale", "--tier", "smoke",
               "--tasks", TASK, "--store", str(store), "--out", str(out), "--timeout", "240"])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    folder = out / "submissions" / "nearest-stale"
    meta = json.loads((folder / "metadata.json").read_text())
    assert meta["status"] == "accepted" and meta["tier"] == "smoke" and meta["tasks"] == [TASK]
    assert meta["seeds"] == [0] and meta["versions"]["uavbench"] and meta["manifest_hash"]
    assert meta["agent_sha256"] == hashlib.sha256(EXAMPLE.read_bytes()).hexdigest()
    assert meta["agent"] == {"name": "nearest-stale", "privileged": False, "learned": False}
    assert meta["results_sha256"] == results_sha256(meta["results"])
    (rec,) = meta["results"]
    assert rec["status"] == "ok" and rec["metrics"]["J"] < rec["metrics"]["J_random"]
    assert (folder / "agent" / "nearest_stale_agent.py").read_bytes() == EXAMPLE.read_bytes()
    assert not (folder / "run").exists() and (folder / "logs" / "stderr.log").exists()
    # the leaderboard was re-rendered with the submission, marked, beside the references
    md = (out / "grid" / "LEADERBOARD.md").read_text()
    assert "| nearest-stale (submission) ‡ | no |" in md and "| greedy-max-aoi |" in md
    assert _store_state(store) == before
    kind = meta["sandbox"]["kind"]
    assert kind in ("bwrap", "landlock") and meta["sandbox"]["enforcement"]["sandbox"] == kind
    assert f"sandbox {kind}; training budget self-reported" in md
    if kind == "landlock" and landlock_abi() > 0:
        assert "only under" in meta["sandbox"]["enforcement"]["writes"]
    ledger = store.with_name("submissions.sqlite")  # the harness's record, beside the store, outside the folder

    assert main(["verify", str(folder), "--ledger", str(ledger)]) == 0
    printed = capsys.readouterr().out
    assert "1 run(s) reproduced" in printed and "checked: the ledger" in printed

    # a results file edited by hand: the hash no longer matches
    edited = json.loads((folder / "metadata.json").read_text())
    edited["results"][0]["metrics"]["J"] -= 500.0
    (folder / "metadata.json").write_text(json.dumps(edited, indent=1))
    res = verify(folder, rerun=False, ledger=ledger)
    assert not res.ok and "results hash mismatch" in res.reasons[0]
    assert main(["verify", str(folder), "--no-rerun", "--ledger", str(ledger)]) == 1
    # ... with the hash recomputed too: the ledger gives it away without a re-run, and says what it did not check
    edited["results_sha256"] = results_sha256(edited["results"])
    (folder / "metadata.json").write_text(json.dumps(edited, indent=1))
    res = verify(folder, rerun=False, ledger=ledger)
    assert not res.ok and any("edited after the harness recorded them" in r for r in res.reasons), res.reasons
    assert "that the scores are reproduced (no re-run)" in res.unchecked
    # ... without a ledger or a key nothing vouches for it: rejected, not accepted on its hash
    res = verify(folder, rerun=False, ledger=tmp_path / "empty-ledger.sqlite")
    assert not res.ok and "the results hash alone cannot show an edited score" in res.reasons[0]
    # ... and the re-run gives the edit away
    res = verify(folder, ledger=tmp_path / "empty-ledger.sqlite")
    assert not res.ok and any("metrics.J" in r for r in res.reasons), res.reasons


BAD_AGENTS = {
    "import_error": "import a_module_that_does_not_exist_42\n",
    "act_raises": """
        def act(self, obs, context):
            raise RuntimeError("boom in act")
    """,
    "wrong_shape": """
        def act(self, obs, context):
            return np.zeros(context.n_envs, dtype=np.int64)
    """,
    "wrong_dtype": """
        def act(self, obs, context):
            return np.full((context.n_envs, context.n_uavs), 0.5)
    """,
    "nan_actions": """
        def act(self, obs, context):
            return np.full((context.n_envs, context.n_uavs), np.nan)
    """,
    "out_of_range": """
        def act(self, obs, context):
            return np.full((context.n_envs, context.n_uavs), 7, dtype=np.int64)
    """,
    "hang": """
        def act(self, obs, context):
            time.sleep(3600)
    """,
    "memory": """
        def act(self, obs, context):
            self.blob = np.ones(2**31)  # 16 GiB
            return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)
    """,
    "over_budget": """
        def adapt(self, env, budget_steps):
            obs, infos = env.reset()
            while True:  # ignores its budget
                obs, rewards, terms, truncs, infos = env.step({a: 3 for a in env.agents if infos[a]["ready"]})
                if not env.agents:
                    obs, infos = env.reset()
    """,
    "writes_outside": """
        def reset(self, context):
            with open(OUTSIDE, "w") as f:
                f.write("pwned")
    """,
}
#: kind -> (submission status, run status, text in the reason)
EXPECTED = {
    "import_error": ("rejected", None, "ModuleNotFoundError"),
    "act_raises": ("accepted", "failed", "RuntimeError: boom in act"),
    "wrong_shape": ("accepted", "failed", "actions must have shape (B, K) = (2, 1), got (2,)"),
    "wrong_dtype": ("accepted", "failed", "actions must be integers in 0..3"),
    "nan_actions": ("accepted", "failed", "is NaN; actions must be integers in 0..3"),
    "out_of_range": ("accepted", "failed", "must be in 0..3, got 7"),
    "hang": ("accepted", "failed", "timeout"),
    "memory": ("accepted", "failed", "MemoryError"),
    "over_budget": ("accepted", "violation", "would exceed the budget"),
}


def _bad_agent(tmp_path: Path, kind: str, outside: Path) -> Path:
    body = BAD_AGENTS[kind]
    if kind == "import_error":
        src = body
    else:
        src = ("import time\nimport numpy as np\nfrom uavbench.agents import Agent\n"
               f"OUTSIDE = {str(outside)!r}\n\n\nclass Bad(Agent):\n"
               + textwrap.indent(textwrap.dedent(body).strip("\n"), "    ") + "\n")
        if "def act" not in body:
            src += ("\n    def act(self, obs, context):\n"
                    "        return np.zeros((context.n_envs, context.n_uavs), dtype=np.int64)\n")
    path = tmp_path / f"bad_{kind}.py"
    path.write_text(src)
    return path


@pytest.mark.parametrize("kind", sorted(BAD_AGENTS))
def test_bad_submissions(kind, reference, tmp_path):
    _, store = reference
    before = _store_state(store)
    out = tmp_path / "leaderboards"
    other = out / "submissions" / "someone-else"  # an earlier submission: must stay as it is
    other.mkdir(parents=True)
    (other / "metadata.json").write_text('{"status": "accepted", "results": []}')
    outside = out / "pwned.txt"
    agent = _bad_agent(tmp_path, kind, outside)
    # the hang needs a per-phase timeout shorter than the sandbox's wall clock
    sub = submit(f"{agent}:Bad", f"bad-{kind}", tier="smoke", tasks=[TASK], out_dir=out, store=store,
                 limits=Limits(memory_mb=2048, timeout_s=120), run_timeout_s=10 if kind == "hang" else 60)
    assert _store_state(store) == before
    assert (other / "metadata.json").read_text() == '{"status": "accepted", "results": []}'
    folder = out / "submissions" / f"bad-{kind}"
    if kind == "writes_outside":
        if sub.sandbox.enforcement.get("sandbox") == "bwrap":  # the host is not there: read-only, or missing
            assert sub.status == "accepted" and sub.records[0]["status"] == "failed"
            assert "Read-only file system" in sub.records[0]["reason"], sub.records[0]["reason"]
        elif landlock_abi() > 0:  # the write is refused: the run fails, nothing is written outside
            assert sub.status == "accepted" and sub.records[0]["status"] == "failed"
            assert "PermissionError" in sub.records[0]["reason"]
        else:  # the after-check sees the write and rejects the submission
            assert sub.status == "rejected" and "wrote outside its run folder" in sub.reason
        assert not outside.exists() or sub.status == "rejected"
        return
    status, run_status, text = EXPECTED[kind]
    assert sub.status == status, (sub.reason, sub.records)
    if status == "rejected":
        assert text in sub.reason and not folder.exists()
        assert not any(p.name.startswith(".") for p in (out / "submissions").iterdir())  # no staging left
        return
    (rec,) = sub.records
    assert rec["status"] == run_status and text in rec["reason"], rec["reason"]
    meta = json.loads((folder / "metadata.json").read_text())
    assert meta["results"] == sub.records and meta["summary"]["ok"] == 0
    md = (out / "grid" / "LEADERBOARD.md").read_text()
    assert f"bad-{kind} (submission)" in md and "Failed runs:" in md


def test_a_hang_past_the_sandbox_wall_clock(reference, tmp_path):
    """With the per-phase timeout as long as the sandbox's wall clock (the default), the sandbox's own wall
    clock kills the whole process, and the unfinished runs are recorded failed with that reason."""
    _, store = reference
    agent = _bad_agent(tmp_path, "hang", tmp_path / "unused")
    sub = submit(f"{agent}:Bad", "hangs", tier="smoke", tasks=[TASK], out_dir=tmp_path / "lb", store=store,
                 limits=Limits(memory_mb=2048, timeout_s=6), render=False)
    assert sub.status == "accepted" and sub.sandbox.status == "timeout"
    (rec,) = sub.records
    assert rec["status"] == "failed" and "sandbox: wall-clock limit of 6 s exceeded" in rec["reason"]
    assert rec["task_id"] == TASK and rec["index"] == 0 and rec["seed"] == 0 and rec["agent"] == "Bad"
