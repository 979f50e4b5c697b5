"""Disaster models: severity ordering, sensors stay inside the area, what `moved` means."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavbench.core.params import SystemParams
from uavbench.tasks import list_tasks, make_task, n_tasks
from uavbench.tasks.disasters import DISASTERS, earthquake, landslide, n_moved, reflect_into


def _shifts(task_id: str, count: int = 40) -> tuple[list[int], np.ndarray]:
    moved, dist = [], []
    for index in range(count):
        t = make_task(task_id, "train", index)
        moved.append(t.moved.size)
        dist.extend(np.linalg.norm(t.after[t.moved] - t.before[t.moved], axis=1))
    return moved, np.asarray(dist)


def test_severity_ordering_on_samples() -> None:
    stats = {v: _shifts(f"uavbench/disaster-{v}-v0") for v in ("mild", "moderate", "severe")}
    mean_moved = {v: np.mean(m) for v, (m, _) in stats.items()}
    mean_dist = {v: d.mean() for v, (_, d) in stats.items()}
    assert mean_moved["mild"] < mean_moved["moderate"] < mean_moved["severe"]
    assert mean_dist["mild"] < mean_dist["moderate"] < mean_dist["severe"]
    assert mean_moved == {"mild": 12, "moderate": 36, "severe": 72}
    assert 40 < mean_dist["mild"] < 60 and 250 < mean_dist["severe"] < 320


def test_severity_variants_share_their_pre_disaster_layouts() -> None:
    for index in (0, 5):
        hashes = {make_task(f"uavbench/disaster-{v}-v0", "test", index).layout_hash("before")
                  for v in ("mild", "moderate", "severe")}
        assert len(hashes) == 1


def test_fleet_variants_use_the_paper_layouts() -> None:
    paper = make_task("uavbench/paper-v0", "test", 2)
    for k in (1, 2, 4):
        t = make_task(f"uavbench/fleet-k{k}-v0", "test", 2)
        assert t.n_uavs == k
        assert t.layout_hash("before") == paper.layout_hash("before")
        assert t.layout_hash("after") == paper.layout_hash("after")


def test_every_task_stays_inside_its_area_and_moved_is_exact() -> None:
    for task_id in list_tasks():
        for split in ("train", "test"):
            for index in range(0, n_tasks(task_id, split), 9):
                t = make_task(task_id, split, index)
                side = t.params.area_side_m
                for layout in (t.before, t.after):
                    assert layout.min() >= 0.0 and layout.max() <= side
                still = np.setdiff1d(np.arange(t.n_sensors), t.moved)
                assert np.array_equal(t.after[still], t.before[still])
                assert np.all(np.any(t.after[t.moved] != t.before[t.moved], axis=1))


def test_landslide_moves_a_contiguous_group_together() -> None:
    params = SystemParams()
    pos = np.random.default_rng(0).uniform(0, 1000, size=(200, 2))
    for seed in range(10):
        after, moved = landslide(pos, params, np.random.default_rng(seed), fraction_moved=0.2, displacement_m=100.0,
                                 jitter_fraction=0.0, spread=0.0)
        assert moved.size == 40
        # The group is the 40 sensors nearest the epicentre (the model's first draw).
        epicentre = np.random.default_rng(seed).random(2) * 1000.0
        dist = np.linalg.norm(pos - epicentre, axis=1)
        unmoved = np.setdiff1d(np.arange(200), moved)
        assert dist[moved].max() <= dist[unmoved].min()
        # Without jitter and spread they share one 100 m shift, except where an edge reflected them.
        shift = after[moved] - pos[moved]
        assert np.all(np.linalg.norm(shift, axis=1) <= 100.0 + 1e-9)
        common = np.median(shift, axis=0)
        unreflected = np.all((pos[moved] + common >= 0) & (pos[moved] + common <= 1000), axis=1)
        assert unreflected.sum() > 0
        assert np.allclose(shift[unreflected], common)
        assert np.isclose(np.linalg.norm(common), 100.0)


def test_n_moved_rounding() -> None:
    assert n_moved(0.3, 120) == 36 and n_moved(0.1, 120) == 12 and n_moved(0.6, 120) == 72
    assert n_moved(0.0, 50) == 0 and n_moved(0.001, 50) == 1 and n_moved(1.0, 7) == 7
    assert n_moved(0.5, 5) == 3  # halves round up
    with pytest.raises(ValueError):
        n_moved(1.5, 10)


@settings(max_examples=60, deadline=None)
@given(
    model=st.sampled_from(["landslide", "earthquake"]),
    side_cells=st.integers(1, 30),
    n=st.integers(1, 60),
    fraction=st.floats(0.0, 1.0),
    displacement=st.floats(0.0, 5000.0),
    seed=st.integers(0, 2**32 - 1),
    edge=st.booleans(),
)
def test_disasters_keep_sensors_inside_the_area(model, side_cells, n, fraction, displacement, seed, edge) -> None:
    params = SystemParams(area_side_m=50.0 * side_cells)
    side = params.area_side_m
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, side, size=(n, 2))
    if edge:  # sensors on the boundary and at the corners
        pos[: n // 2] = rng.choice([0.0, side], size=(n // 2, 2))
    after, moved = DISASTERS[model].apply(pos, params, rng, fraction_moved=fraction, displacement_m=displacement)
    assert after.shape == pos.shape
    assert np.all(np.isfinite(after)) and after.min() >= 0.0 and after.max() <= side
    assert moved.size == n_moved(fraction, n)
    assert np.array_equal(np.sort(np.unique(moved)), moved)


@given(st.lists(st.floats(-1e5, 1e5), min_size=1, max_size=50), st.floats(1.0, 2000.0))
def test_reflect_into_folds_into_the_interval(values, side) -> None:
    x = np.asarray(values)
    y = reflect_into(x, side)
    assert np.all((y >= 0) & (y <= side))
    inside = (x >= 0) & (x <= side)
    assert np.array_equal(y[inside], x[inside])


def test_earthquake_moves_independently() -> None:
    params = SystemParams()
    pos = np.random.default_rng(1).uniform(300, 700, size=(100, 2))
    after, moved = earthquake(pos, params, np.random.default_rng(2), fraction_moved=0.5, displacement_m=100.0)
    shift = after[moved] - pos[moved]
    lengths = np.linalg.norm(shift, axis=1)
    assert moved.size == 50 and np.all((lengths >= 50 - 1e-9) & (lengths <= 150 + 1e-9))
    directions = shift / lengths[:, None]
    assert np.linalg.norm(directions.mean(axis=0)) < 0.4  # no common direction
