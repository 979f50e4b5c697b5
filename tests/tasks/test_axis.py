"""The axis of each shipped family comes from its variants: N for density, the grid side (N in step) for grid,
K for fleet, the variants' order for disaster severity (the model changes), none for the one-variant paper family."""

from __future__ import annotations

from dataclasses import replace

from uavbench.tasks import task_spec
from uavbench.tasks.axis import axis_of_variants, family_axis


def test_the_shipped_families_axes():
    assert family_axis("paper") is None
    density = family_axis("density")
    assert density.field == "n_sensors" and density.values["uavbench/density-n40-v0"] == 40.0
    grid = family_axis("grid")
    assert grid.field == "cells_per_side" and "N varies with it" in grid.label
    assert grid.values["uavbench/grid-30x30-v0"] == 30.0
    fleet = family_axis("fleet")
    assert fleet.field == "n_uavs" and sorted(set(fleet.values.values())) == [1.0, 2.0, 4.0]
    assert fleet.values["uavbench/fleet-k4-v1"] == fleet.values["uavbench/fleet-k4-v0"] == 4.0  # v1 sits with v0
    disaster = family_axis("disaster")
    assert disaster.ordinal and list(disaster.ticks.values()) == ["mild", "moderate", "severe"]
    assert family_axis("no-such-family") is None


def test_fields_that_do_not_vary_in_step_give_an_ordinal_axis():
    base = task_spec("uavbench/density-n40-v0")
    a = replace(base, task_id="t/a", variant="a", n_sensors=40, cells_per_side=10)
    b = replace(base, task_id="t/b", variant="b", n_sensors=80, cells_per_side=30)
    c = replace(base, task_id="t/c", variant="c", n_sensors=60, cells_per_side=20)
    assert axis_of_variants("t", [a, b, c]).field == "cells_per_side"  # N rises with C: in step
    d = replace(c, task_id="t/d", variant="d", n_sensors=100)
    axis = axis_of_variants("t", [a, b, d])  # N: 40, 80, 100 against C: 10, 30, 20: not in step
    assert axis.ordinal and axis.ticks == {0.0: "a", 1.0: "b", 2.0: "d"}
    assert axis_of_variants("t", [a]) is None
