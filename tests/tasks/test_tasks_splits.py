"""Train and test splits are disjoint, and the shipped manifest pins the test tasks."""

from __future__ import annotations

import json

import pytest

from uavbench.tasks import list_tasks, make_task, n_tasks, task_spec
from uavbench.tasks.manifest import build_manifest, check_manifest, load_manifest, main, write_manifest
from uavbench.tasks.registry import Registry, default_registry


def _test_hashes() -> set[str]:
    manifest = load_manifest()
    return {entry[phase] for e in manifest["tasks"].values() for entry in e["test"] for phase in ("before", "after")}


def test_shipped_manifest_matches_the_regenerated_test_tasks() -> None:
    assert check_manifest() == []


def test_manifest_covers_every_test_task_of_every_id() -> None:
    manifest = load_manifest()
    assert list(manifest["tasks"]) == list_tasks()
    for task_id, entry in manifest["tasks"].items():
        assert [e["index"] for e in entry["test"]] == list(range(n_tasks(task_id, "test")))
        assert entry["test"][0]["seed"] == task_spec(task_id).test_seeds.start


def test_no_train_task_collides_with_any_test_layout() -> None:
    test = _test_hashes()
    for task_id in list_tasks():
        for index in range(n_tasks(task_id, "train")):
            task = make_task(task_id, "train", index)
            for phase in ("before", "after"):
                assert task.layout_hash(phase) not in test, f"{task_id} train {index} {phase} equals a test layout"


def test_train_and_test_seed_ranges_are_disjoint_on_every_stream() -> None:
    specs = [task_spec(i) for i in list_tasks()]
    for a in specs:
        assert not a.train_seeds.overlaps(a.test_seeds)
        for b in specs:
            if a.stream == b.stream:
                assert not a.train_seeds.overlaps(b.test_seeds), (a.task_id, b.task_id)


def test_registry_rejects_a_train_range_overlapping_a_test_range_on_the_same_stream() -> None:
    import dataclasses

    from uavbench.tasks.types import SeedRange

    spec = task_spec("uavbench/paper-v0")
    clash = dataclasses.replace(spec, task_id="uavbench/paper-v9", train_seeds=SeedRange(spec.test_seeds.start + 5, 10),
                                test_seeds=SeedRange(5_000_000, 5))
    registry = Registry()
    registry.register(spec)
    with pytest.raises(ValueError, match="overlap"):
        registry.register(clash)


def test_write_manifest_refuses_to_change_an_existing_id(tmp_path) -> None:
    path = tmp_path / "manifest.json"
    write_manifest(path)
    assert check_manifest(path) == []
    data = json.loads(path.read_text())
    data["tasks"]["uavbench/paper-v0"]["test"][3]["after"] = "0" * 64
    path.write_text(json.dumps(data))
    problems = check_manifest(path)
    assert any("uavbench/paper-v0 test index 3: after" in p for p in problems)
    assert main(["--path", str(path)]) == 1
    with pytest.raises(RuntimeError, match="bump the family's version"):
        write_manifest(path)
    write_manifest(path, force=True)
    assert main(["--path", str(path)]) == 0


def test_build_manifest_is_deterministic() -> None:
    registry = default_registry()
    assert build_manifest(registry) == build_manifest(registry)
