"""The `uavbench tasks` command and the renderer."""

from __future__ import annotations

import json

from uavbench.cli import main
from uavbench.tasks import list_tasks, make_task, render_task

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_tasks_lists_every_id(capsys) -> None:
    assert main(["tasks"]) == 0
    out = capsys.readouterr().out
    for task_id in list_tasks():
        assert task_id in out
    assert "landslide 30% 150 m" in out and "earthquake 60% 300 m" in out


def test_tasks_json(capsys) -> None:
    assert main(["tasks", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [d["task_id"] for d in data] == list_tasks()


def test_tasks_show_prints_and_renders(tmp_path, capsys) -> None:
    out = tmp_path / "sub" / "severe.png"
    argv = ["tasks", "show", "uavbench/disaster-severe-v0", "--split", "train", "--index", "3", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    task = make_task("uavbench/disaster-severe-v0", "train", 3)
    assert "uavbench/disaster-severe-v0" in text and task.layout_hash("after") in text and str(out) in text
    assert out.read_bytes()[:8] == PNG_MAGIC


def test_tasks_show_bad_input_is_a_clean_error(capsys) -> None:
    assert main(["tasks", "show", "uavbench/paper-v9", "--no-png"]) == 2
    assert "did you mean 'uavbench/paper-v0'" in capsys.readouterr().err
    assert main(["tasks", "show", "uavbench/paper-v0", "--index", "99", "--no-png"]) == 2
    assert "0..19" in capsys.readouterr().err


def test_no_command_prints_help(capsys) -> None:
    assert main([]) == 2
    assert "tasks" in capsys.readouterr().out


def test_render_task_without_moves(tmp_path) -> None:
    import dataclasses

    import numpy as np

    task = make_task("uavbench/grid-10x10-v0")
    calm = dataclasses.replace(task, after=task.before, moved=np.zeros(0, dtype=np.int64), disaster="none")
    path = render_task(calm, tmp_path / "calm.png")
    assert path.read_bytes()[:8] == PNG_MAGIC
