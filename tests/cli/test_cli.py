"""Bad input to the command itself, as a new user would type it: refused up front with a one-line reason and
exit status 2, nothing written; failed runs make `uavbench run` exit 1 (listed last) unless told otherwise;
the sandbox falls back to Landlock, saying so, where bubblewrap cannot run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from uavbench.bench.submission import bwrap
from uavbench.bench.submission.sandbox import SandboxUnavailable, choose_sandbox
from uavbench.bench.submission.submit import submit
from uavbench.cli import main

AGENTS = Path(__file__).resolve().parents[1] / "bench" / "engine_agents" / "bad_agents.py"
EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "nearest_stale_agent.py"
TASK = "uavbench/grid-10x10-v0"


def _run(tmp_path: Path, *args: str) -> list[str]:
    return ["run", "--tier", "smoke", "--tasks", TASK, "--store", str(tmp_path / "runs" / "r.sqlite"),
            "--no-progress", "--executor", "inline", *args]


@pytest.mark.parametrize("agents, text", [
    (["tuor"], "unknown agent 'tuor' (did you mean 'tour'?)"),
    (["random", "/no/such/dir/agent.py:Agent"], "agent file '/no/such/dir/agent.py' does not exist"),
    (["no_such_package_42.agents:Agent"], "no module named 'no_such_package_42'"),
])
def test_unknown_agents_are_refused_before_anything_runs(agents, text, tmp_path, capsys):
    assert main(_run(tmp_path, "--agents", *agents)) == 2
    err = capsys.readouterr().err
    assert text in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "runs").exists()  # no store, no leaderboard


def test_a_store_that_is_not_a_database_is_a_one_line_error(tmp_path, capsys):
    bad = tmp_path / "runs" / "r.sqlite"
    bad.parent.mkdir()
    bad.write_text("this is not an SQLite file\n" * 100)
    assert main(_run(tmp_path, "--agents", "random")) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"uavbench: error: {bad} cannot be used as a results store: file is not a database"
    assert main(["leaderboard", "--store", str(bad), "--out", str(tmp_path / "lb")]) == 2
    assert f"{bad} cannot be used as a results store" in capsys.readouterr().err
    assert bad.read_text().startswith("this is not an SQLite file")  # left as it was


def test_failed_runs_make_run_exit_1_and_are_printed_last(tmp_path, capsys):
    args = _run(tmp_path, "--agents", "random", f"{AGENTS}:RaisingAgent")
    assert main(args) == 1
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[-1].startswith("exit status 1: some runs failed")
    assert lines[-2].startswith("  failed: RaisingAgent") and lines[-3] == "1 of 2 run(s) did not end ok:"
    assert main([*args, "--allow-failures"]) == 0  # resumed: both runs are in the store, the failure is kept
    assert "1 of 2 run(s) did not end ok:" in capsys.readouterr().out


@pytest.fixture
def no_bwrap(monkeypatch):
    """As on a machine without bubblewrap."""
    bwrap.bwrap_status.cache_clear()
    monkeypatch.setattr(bwrap, "find_bwrap", lambda: None)
    monkeypatch.delenv("UAVBENCH_SANDBOX", raising=False)
    yield
    bwrap.bwrap_status.cache_clear()


def test_without_bubblewrap_the_sandbox_falls_back_saying_so(no_bwrap, tmp_path, capsys):
    kind, note = choose_sandbox("auto")
    assert kind == "landlock" and note.startswith("fallback: bubblewrap is not installed")
    with pytest.raises(SandboxUnavailable, match="the bwrap sandbox cannot run here: bubblewrap is not installed"):
        choose_sandbox("bwrap")
    rc = main(["submit", f"{EXAMPLE}:NearestStaleAgent", "--name", "fallback", "--tier", "smoke", "--tasks", TASK,
               "--out", str(tmp_path / "lb"), "--ledger", str(tmp_path / "ledger.sqlite"), "--no-render"])
    printed = capsys.readouterr().out
    assert rc == 0, printed
    assert "sandbox  " in printed and "Landlock (fallback: bubblewrap is not installed" in printed
    meta = json.loads((tmp_path / "lb" / "submissions" / "fallback" / "metadata.json").read_text())
    assert meta["sandbox"]["kind"] == "landlock"
    assert meta["sandbox"]["enforcement"]["fallback"].startswith("fallback: bubblewrap is not installed")
    assert main(["submit", f"{EXAMPLE}:NearestStaleAgent", "--name", "strict", "--tier", "smoke", "--tasks", TASK,
                 "--out", str(tmp_path / "lb"), "--sandbox", "bwrap", "--no-render"]) == 2
    assert "the bwrap sandbox cannot run here" in capsys.readouterr().err
    assert not (tmp_path / "lb" / "submissions" / "strict").exists()


def test_a_submission_records_the_sandbox_on_its_leaderboard_row(tmp_path):
    sub = submit(f"{EXAMPLE}:NearestStaleAgent", "row", tier="smoke", tasks=[TASK], out_dir=tmp_path / "lb",
                 ledger=tmp_path / "ledger.sqlite")
    kind = sub.metadata["sandbox"]["kind"]
    md = (tmp_path / "lb" / "grid" / "LEADERBOARD.md").read_text()
    assert f"- ‡ row (submission): sandbox {kind}; training budget self-reported" in md
