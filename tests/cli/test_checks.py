"""Every command's bad numbers and names, one row each: exit status 2, one line on stderr naming the argument
and what it allows, and nothing made in the working folder (no store, leaderboard or submission folder)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from uavbench.cli import COMMANDS, main

EXAMPLE = str(Path(__file__).resolve().parents[2] / "examples" / "nearest_stale_agent.py") + ":NearestStaleAgent"
TASK = "uavbench/grid-10x10-v0"
SEED, INT1, POS, NONNEG = "an integer >= 0 (a seed)", "an integer >= 1", "a finite number > 0", "a finite number >= 0"
INDEX = "an integer >= 0 (an index inside the split)"
OUTSIDE = "is outside the test split of"
NAME = "letters, digits, '.', '_' or '-'"
MISSING = "no such folder or file (it must exist)"

# (command line, the argument it names, what the message says is allowed or wrong); "existing" is a folder
# the test makes first, "o" one the command would make
CASES = [
    (["tasks", "show", "uavbench/nope-v0"], "ID", "unknown task id"),
    (["tasks", "show", TASK, "--index", "-1"], "--index", INDEX),
    (["tasks", "show", TASK, "--index", "100000"], "--index", "is outside the test split of"),
    (["tasks", "show", TASK, "--split", "valid"], "--split", "invalid choice"),
    (["run", "--seeds", "-3"], "--seeds", SEED),
    (["run", "--seeds", "1.5"], "--seeds", SEED),
    (["run", "--workers", "0"], "--workers", INT1),
    (["run", "--timeout", "0"], "--timeout", POS),
    (["run", "--timeout", "inf"], "--timeout", POS),
    (["run", "--memory-mb", "-1"], "--memory-mb", "an integer >= 0"),
    (["run", "--indices", "-1"], "--indices", INDEX),
    (["run", "--tasks", TASK, "--indices", "100000"], "--indices", OUTSIDE),
    (["run", "--tasks", "uavbench/nope-v0"], "--tasks", "unknown task id"),
    (["run", "--family", "nope"], "--family", "unknown family 'nope'"),
    (["run", "--tier", "nope"], "--tier", "unknown tier 'nope'"),
    (["run", "--agents", "tuor"], "--agents", "unknown agent 'tuor'"),
    (["run", "--resume-from", "nowhere"], "--resume-from", MISSING),
    (["pretrain", "--out", "o", "--seeds", "-1"], "--seeds", SEED),
    (["pretrain", "--out", "o", "--tier", "nope"], "--tier", "unknown tier"),
    (["pretrain", "--out", "o", "--family", "nope"], "--family", "unknown family"),
    (["pretrain", "--out", "o", "--agents", "nowhere.py:A"], "--agents", "agent file 'nowhere.py' does not exist"),
    (["submit", EXAMPLE, "--name", "a/b"], "--name", NAME),
    (["submit", EXAMPLE, "--name", ".."], "--name", NAME),
    (["submit", EXAMPLE, "--name", ""], "--name", NAME),
    (["submit", EXAMPLE, "--name", "a", "--seeds", "-1"], "--seeds", SEED),
    (["submit", EXAMPLE, "--name", "a", "--indices", "100000"], "--indices", OUTSIDE),
    (["submit", EXAMPLE, "--name", "a", "--indices", "-2"], "--indices", INDEX),
    (["submit", EXAMPLE, "--name", "a", "--memory-mb", "0"], "--memory-mb", INT1),
    (["submit", EXAMPLE, "--name", "a", "--timeout", "-5"], "--timeout", POS),
    (["submit", EXAMPLE, "--name", "a", "--disk-mb", "0"], "--disk-mb", INT1),
    (["submit", EXAMPLE, "--name", "a", "--cpu-s", "0"], "--cpu-s", INT1),
    (["submit", EXAMPLE, "--name", "a", "--run-timeout", "0"], "--run-timeout", POS),
    (["submit", EXAMPLE, "--name", "a", "--tier", "nope"], "--tier", "unknown tier"),
    (["submit", EXAMPLE, "--name", "a", "--tasks", "uavbench/nope-v0"], "--tasks", "unknown task id"),
    (["submit", "nowhere.py:A", "--name", "a"], "AGENT", "agent file 'nowhere.py' does not exist"),
    (["submit", EXAMPLE, "--name", "a", "--store", "nowhere"], "--store", MISSING),
    (["submit", EXAMPLE, "--name", "a", "--key-file", "nowhere"], "--key-file", MISSING),
    (["verify", "nowhere"], "FOLDER", MISSING),
    (["verify", "existing", "--rtol", "-1"], "--rtol", NONNEG),
    (["leaderboard", "--store", "nowhere"], "--store", MISSING),
    (["leaderboard", "--family", "nope"], "--family", "unknown family"),
    (["leaderboard", "--key-file", "nowhere"], "--key-file", MISSING),
    (["plot", "--store", "nowhere"], "--store", MISSING),
    (["plot", "--submissions", "nowhere"], "--submissions", MISSING),
    (["plot", "--family", "nope"], "--family", "unknown family"),
    (["render", "random", "--task", "uavbench/nope-v0", "--out", "o"], "--task", "unknown task id"),
    (["render", "random", "--task", TASK, "--out", "o", "--index", "-1"], "--index", INDEX),
    (["render", "random", "--task", TASK, "--out", "o", "--index", "100000"], "--index", "outside the test split"),
    (["render", "random", "--task", TASK, "--out", "o", "--seed", "-1"], "--seed", SEED),
    (["render", "random", "--task", TASK, "--out", "o", "--fps", "0"], "--fps", INT1),
    (["render", "random", "--task", TASK, "--out", "o", "--max-frames", "0"], "--max-frames", INT1),
    (["render", "tuor", "--task", TASK, "--out", "o"], "AGENT", "unknown agent 'tuor'"),
    (["evaluate", "nowhere"], "CHECKPOINT_DIR", MISSING),
    (["evaluate", "existing", "--episodes", "0"], "--episodes", INT1),
    (["evaluate", "existing", "--seed", "-1"], "--seed", SEED),
    (["evaluate", "existing", "--task", "uavbench/nope-v0"], "--task", "unknown task id"),
    (["evaluate", "existing", "--task", TASK, "--split", "train", "--index", "100000"], "--index",
     "outside the train split"),
    (["recheck", "nowhere"], "paths", MISSING),
    (["recheck", "existing", "--per-agent", "0"], "--per-agent", INT1),
    (["recheck", "existing", "--rtol", "-1"], "--rtol", NONNEG),
    (["recheck", "existing", "--workers", "0"], "--workers", INT1),
    (["recheck", "existing", "--tier", "nope"], "--tier", "unknown tier"),
]


def _commands() -> set[str]:
    subparsers = argparse.ArgumentParser().add_subparsers()
    for add in COMMANDS:
        add(subparsers)
    return set(subparsers.choices)


def test_the_table_covers_every_command():
    assert {argv[0] for argv, _, _ in CASES} == _commands()


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize("argv, flag, allowed", CASES, ids=[" ".join(c[0])[:60] for c in CASES])
def test_bad_input_exits_2_with_one_line_before_writing_anything(argv, flag, allowed, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "existing").mkdir()
    before = _tree(tmp_path)
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(f"uavbench {argv[0]}") and f": error: argument {flag}: " in err and allowed in err, err
    assert _tree(tmp_path) == before  # no store, leaderboard, submission or output folder
