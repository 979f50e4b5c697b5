"""The registry and the Task record: ids, specs, errors for bad input."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest

from uavbench.core.params import SystemParams
from uavbench.tasks import Task, list_tasks, make_task, n_tasks, task_spec
from uavbench.tasks.registry import Registry

REQUIRED_IDS = [
    f"uavbench/{name}-v{version}"
    for version in (0, 1)  # v1: the same tasks under the "discover" information model
    for name in ("paper", *(f"density-n{n}" for n in (40, 80, 120, 160, 200)),
                 *(f"disaster-{s}" for s in ("mild", "moderate", "severe")),
                 *(f"grid-{c}x{c}" for c in (10, 20, 30)), *(f"fleet-k{k}" for k in (1, 2, 4)))
]


def test_v1_ids_are_the_v0_tasks_under_discovery() -> None:
    for task_id in (i for i in REQUIRED_IDS if i.endswith("-v0")):
        v0, v1 = make_task(task_id, "test", 1), make_task(task_id[:-1] + "1", "test", 1)
        assert (v0.information, v1.information) == ("full", "discover")
        assert np.array_equal(v0.before, v1.before) and np.array_equal(v0.after, v1.after)


def test_the_catalogue_holds_the_required_ids() -> None:
    ids = list_tasks()
    assert sorted(ids) == sorted(REQUIRED_IDS)
    assert len(set(ids)) == len(ids)


@pytest.mark.parametrize(
    ("task_id", "n", "cells", "side", "k", "model", "fraction", "displacement"),
    [
        ("uavbench/paper-v0", 120, 20, 1000.0, 1, "landslide", 0.3, 150.0),
        ("uavbench/density-n40-v0", 40, 20, 1000.0, 1, "landslide", 0.3, 150.0),
        ("uavbench/density-n200-v0", 200, 20, 1000.0, 1, "landslide", 0.3, 150.0),
        ("uavbench/disaster-mild-v0", 120, 20, 1000.0, 1, "landslide", 0.1, 50.0),
        ("uavbench/disaster-severe-v0", 120, 20, 1000.0, 1, "earthquake", 0.6, 300.0),
        ("uavbench/grid-10x10-v0", 30, 10, 500.0, 1, "landslide", 0.3, 150.0),
        ("uavbench/grid-30x30-v0", 270, 30, 1500.0, 1, "landslide", 0.3, 150.0),
        ("uavbench/fleet-k4-v0", 120, 20, 1000.0, 4, "landslide", 0.3, 150.0),
    ],
)
def test_variant_parameters(task_id, n, cells, side, k, model, fraction, displacement) -> None:
    spec = task_spec(task_id)
    assert (spec.n_sensors, spec.cells_per_side, spec.n_uavs) == (n, cells, k)
    assert spec.params.area_side_m == side and spec.params.cells_per_side == cells
    assert spec.params == SystemParams(area_side_m=side)  # Table I otherwise
    disaster = spec.disaster
    assert (disaster.model, disaster.fraction_moved, disaster.displacement_m) == (model, fraction, displacement)
    task = make_task(task_id, "test", 0)
    assert task.layout("before").shape == (n, 2) and task.n_uavs == k and task.disaster == model
    assert task.params == spec.params and task.family == spec.family and task.variant == spec.variant


def test_task_record() -> None:
    task = make_task("uavbench/paper-v0")
    assert (task.task_id, task.split, task.index, task.seed) == ("uavbench/paper-v0", "test", 0, 1_000_000)
    assert make_task("uavbench/paper-v0", "train", 3).seed == 3
    assert task.layout("before") is task.before and task.layout("after") is task.after
    expected = hashlib.sha256(np.round(task.after, 6).astype("<f8").tobytes()).hexdigest()
    assert task.layout_hash("after") == expected
    assert task.moved.dtype == np.int64 and np.all(np.diff(task.moved) > 0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        task.seed = 3  # type: ignore[misc]
    with pytest.raises(ValueError):
        task.before[0, 0] = 1.0
    with pytest.raises(ValueError, match="phase must be one of"):
        task.layout("during")
    with pytest.raises(ValueError, match="phase"):
        task.layout_hash("later")
    assert [f.name for f in dataclasses.fields(Task)] == [
        "task_id", "family", "variant", "split", "index", "params", "n_uavs", "before", "after", "moved",
        "disaster", "seed", "information",
    ]


def test_task_rejects_positions_outside_the_area() -> None:
    task = make_task("uavbench/grid-10x10-v0")
    bad = task.after.copy()
    bad[0] = [600.0, 10.0]
    with pytest.raises(ValueError, match="outside the area"):
        dataclasses.replace(task, after=bad)


def test_unknown_id_suggests_close_matches() -> None:
    with pytest.raises(ValueError, match=r"did you mean 'uavbench/paper-v0'"):
        make_task("uavbench/paper-v9")
    with pytest.raises(ValueError, match=r"did you mean 'uavbench/disaster-severe-v0'"):
        task_spec("uavbench/disaster-sever-v0")
    with pytest.raises(ValueError, match=r"did you mean 'uavbench/grid-30x30-v0'"):
        n_tasks("grid-30x30-v0", "test")
    with pytest.raises(ValueError, match="known ids"):
        make_task("zzz")


def test_index_out_of_range_names_the_range() -> None:
    count = n_tasks("uavbench/paper-v0", "test")
    assert count == 20 and n_tasks("uavbench/paper-v0", "train") == 100
    with pytest.raises(ValueError, match=rf"valid indices are 0\.\.{count - 1}"):
        make_task("uavbench/paper-v0", "test", count)
    with pytest.raises(ValueError, match=r"0\.\.99"):
        make_task("uavbench/paper-v0", "train", -1)
    with pytest.raises(TypeError, match="index must be an int"):
        make_task("uavbench/paper-v0", "test", 1.0)  # type: ignore[arg-type]


def test_bad_split() -> None:
    with pytest.raises(ValueError, match=r"split must be one of \('train', 'test'\), got 'val'"):
        make_task("uavbench/paper-v0", "val")
    with pytest.raises(ValueError, match="split"):
        n_tasks("uavbench/paper-v0", "validation")


def test_registering_an_id_twice_fails() -> None:
    registry = Registry()
    spec = task_spec("uavbench/paper-v0")
    registry.register(spec)
    with pytest.raises(ValueError, match="already registered"):
        registry.register(spec)
    assert registry.ids() == ["uavbench/paper-v0"]


def test_registering_a_family_twice_fails_and_leaves_nothing_half_added(tmp_path) -> None:
    from uavbench.tasks.registry import default_registry

    registry = Registry()
    family = default_registry().families()[0]
    registry.register_family(family)
    with pytest.raises(ValueError, match="already registered"):
        registry.register_family(family)
    renamed = dataclasses.replace(family, family="other")
    with pytest.raises(ValueError, match="already registered"):
        registry.register_family(renamed)
    assert registry.ids() == [s.task_id for s in family.variants]


def test_to_dict_is_json_ready() -> None:
    import json

    data = task_spec("uavbench/grid-10x10-v0").to_dict()
    assert json.loads(json.dumps(data))["params"]["area_side_m"] == 500.0
