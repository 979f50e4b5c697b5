"""Every generator is deterministic: the same task is bit-identical across processes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from uavbench.tasks import list_tasks, make_task, n_tasks
from uavbench.tasks.generator import stream_key, task_rngs

REPO = Path(__file__).resolve().parents[2]

_SCRIPT = """
import json, sys
from uavbench.tasks import list_tasks, make_task, n_tasks
out = {}
for task_id in list_tasks():
    for split in ("train", "test"):
        for index in (0, n_tasks(task_id, split) - 1):
            t = make_task(task_id, split, index)
            out[f"{task_id}|{split}|{index}"] = [t.seed, t.layout_hash("before"), t.layout_hash("after"),
                                                t.moved.tolist(), t.after.tobytes().hex()]
json.dump(out, sys.stdout)
"""


def _hashes_here() -> dict[str, list]:
    out = {}
    for task_id in list_tasks():
        for split in ("train", "test"):
            for index in (0, n_tasks(task_id, split) - 1):
                t = make_task(task_id, split, index)
                out[f"{task_id}|{split}|{index}"] = [t.seed, t.layout_hash("before"), t.layout_hash("after"),
                                                    t.moved.tolist(), t.after.tobytes().hex()]
    return out


def test_same_tasks_in_a_fresh_process_with_another_hash_seed() -> None:
    here = _hashes_here()
    for hash_seed in ("1", "4242"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed,
                   PYTHONPATH=os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")])))
        result = subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True, env=env,
                                cwd=REPO, check=True, timeout=120)
        there = json.loads(result.stdout)
        assert there.keys() == here.keys()
        for key in here:
            assert there[key] == here[key], f"{key} differs between processes"


def test_repeated_generation_is_bit_identical() -> None:
    for task_id in list_tasks():
        a, b = make_task(task_id, "train", 7), make_task(task_id, "train", 7)
        assert a.before.tobytes() == b.before.tobytes()
        assert a.after.tobytes() == b.after.tobytes()
        assert np.array_equal(a.moved, b.moved)


def test_stream_key_is_stable_crc32() -> None:
    # zlib.crc32 of the UTF-8 name, not Python's salted hash(): a pinned value.
    assert stream_key("paper-default") == 0x0D8FC4D3
    first = task_rngs("disaster", 3)[0].random(3)
    again = task_rngs("disaster", 3)[0].random(3)
    assert first.tobytes() == again.tobytes()


def test_distinct_indices_give_distinct_layouts() -> None:
    count = n_tasks("uavbench/paper-v0", "test")
    hashes = {make_task("uavbench/paper-v0", "test", i).layout_hash("before") for i in range(count)}
    assert len(hashes) == count
