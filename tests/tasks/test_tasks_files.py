"""The declarative family files: shipped copies, the loader and its error messages."""

from __future__ import annotations

from pathlib import Path

import pytest

from uavbench.tasks import TaskFileError
from uavbench.tasks.loader import load_family_file, task_id_for
from uavbench.tasks.registry import Registry

REPO = Path(__file__).resolve().parents[2]
PACKAGE_FILES = REPO / "uavbench" / "tasks" / "families"

GOOD = """
family = "toy"
version = 2
description = "a toy family"

[defaults]
cells_per_side = 4
cell_side_m = 50.0
n_uavs = 1
disaster = { model = "earthquake", fraction_moved = 0.5, displacement_m = 40.0 }
train_seeds = { start = 0, count = 5 }
test_seeds = { start = 100, count = 3 }

[[variants]]
name = "default"
n_sensors = 10

[[variants]]
name = "big"
n_sensors = 20
params = { horizon_s = 600.0 }
disaster = { model = "landslide", fraction_moved = 0.2, displacement_m = 30.0, jitter_fraction = 0.0 }
"""


def test_top_level_copies_are_byte_identical() -> None:
    package = sorted(p.name for p in PACKAGE_FILES.glob("*.toml"))
    top = sorted(p.name for p in (REPO / "tasks").glob("*.toml"))
    assert package and package == top, "run: cp uavbench/tasks/families/*.toml tasks/"
    for name in package:
        assert (REPO / "tasks" / name).read_bytes() == (PACKAGE_FILES / name).read_bytes(), name


def test_a_good_file_loads_and_registers(tmp_path) -> None:
    path = tmp_path / "toy.toml"
    path.write_text(GOOD)
    registry = Registry()
    family = registry.load_file(path)
    assert registry.ids() == ["uavbench/toy-v2", "uavbench/toy-big-v2"]
    big = registry.spec("uavbench/toy-big-v2")
    assert big.params.horizon_s == 600.0 and big.params.area_side_m == 200.0
    assert big.disaster.options == (("jitter_fraction", 0.0),)
    assert family.description == "a toy family"
    task = registry.make("uavbench/toy-big-v2", "train", 4)
    assert task.n_sensors == 20 and task.moved.size == 4
    assert registry.n_tasks("uavbench/toy-v2", "test") == 3
    with pytest.raises(ValueError, match="already registered"):
        registry.load_file(path)


def test_task_id_rule() -> None:
    assert task_id_for("paper", "default", 0) == "uavbench/paper-v0"
    assert task_id_for("grid", "30x30", 1) == "uavbench/grid-30x30-v1"


@pytest.mark.parametrize(
    ("old", "new", "field", "expected"),
    [
        ('n_sensors = 10', 'n_sensors = "10"', "variants[0] (name 'default').n_sensors", "an integer >= 1"),
        ('n_sensors = 10', 'n_sensors = 0', "variants[0] (name 'default').n_sensors", "an integer >= 1"),
        ('n_sensors = 10\n', '\n', "variants[0] (name 'default').n_sensors", "a value"),
        ('version = 2', 'version = -1', "version", "an integer >= 0"),
        ('family = "toy"', 'family = "To-y"', "family", "a family name"),
        ('cells_per_side = 4', 'cell_per_side = 4', "defaults.cell_per_side", "did you mean 'cells_per_side'"),
        ('model = "earthquake"', 'model = "flood"', "defaults.disaster.model", "one of 'landslide'"),
        ('fraction_moved = 0.5', 'fraction_moved = 1.5', "defaults.disaster.fraction_moved", "a number in [0, 1]"),
        ('fraction_moved = 0.5, ', '', "defaults.disaster.fraction_moved", "required by the 'earthquake' model"),
        ('jitter_fraction = 0.0', 'jiter_fraction = 0.0', "variants[1] (name 'big').disaster.jiter_fraction",
         "did you mean 'jitter_fraction'"),
        ('start = 100, count = 3', 'start = 3, count = 3', "defaults.test_seeds", "disjoint from train_seeds"),
        ('start = 100, count = 3', 'start = 100', "defaults.test_seeds.count", "an integer"),
        ('horizon_s = 600.0', 'horizon = 600.0', "variants[1] (name 'big').params.horizon", "did you mean 'horizon_s'"),
        ('horizon_s = 600.0', 'horizon_s = -5.0', "variants[1] (name 'big').params", "valid system parameters"),
        ('horizon_s = 600.0', 'area_side_m = 600.0', "variants[1] (name 'big').params.area_side_m", "one of the keys"),
        ('cell_side_m = 50.0', 'cell_side_m = 80.0', "defaults.cell_side_m",
         "valid system parameters"),
        ('name = "big"', 'name = "default"', "variants[1].name", "a (name, version) not used by another variant"),
        ('name = "big"', 'name = "Big One"', "variants[1].name", "a name of lower-case letters"),
        ('[[variants]]\nname = "default"', '[[variantz]]\nname = "default"', "variantz", "one of the keys"),
    ],
)
def test_malformed_files_name_the_file_the_field_and_the_expectation(tmp_path, old, new, field, expected) -> None:
    assert old in GOOD
    path = tmp_path / "broken.toml"
    path.write_text(GOOD.replace(old, new, 1))
    with pytest.raises(TaskFileError) as info:
        load_family_file(path)
    message = str(info.value)
    assert str(path) in message
    assert repr(field) in message, message
    assert expected in message, message
    assert info.value.field == field


def test_invalid_toml_names_the_file(tmp_path) -> None:
    path = tmp_path / "syntax.toml"
    path.write_text('family = "toy\nversion = 0\n')
    with pytest.raises(TaskFileError, match=r"syntax\.toml.*valid TOML"):
        load_family_file(path)


def test_a_file_without_variants_is_rejected(tmp_path) -> None:
    path = tmp_path / "empty.toml"
    path.write_text('family = "toy"\nversion = 0\ndescription = "x"\n')
    with pytest.raises(TaskFileError, match=r"'variants'.*non-empty array"):
        load_family_file(path)
