"""Deterministic task generation: `generate_task(spec, split, index) -> Task`.

Random streams. The task `(spec, split, index)` uses the integer seed
`seed = spec.seeds(split).start + index` and the root
`numpy.random.SeedSequence([crc32(spec.stream), seed])`, where `crc32` is `zlib.crc32` of the
UTF-8 stream name (`"{family}-{variant}"` unless the family file names another). The root
spawns two children: the first draws the pre-disaster layout, the second the disaster, each
through `numpy.random.Generator(PCG64(child))`. Only integers enter the seed (never Python's
salted `hash()`), so a task is bit-identical in every process and on every machine with the
same NumPy; `test_manifest.json` records the hashes and catches any drift.

Variants sharing a stream share their pre-disaster layouts for equal seeds (and their
post-disaster layouts too when their disasters are equal): the severity variants compare
disasters on the same layouts, and the fleet variants use the paper variant's layouts.
"""

from __future__ import annotations

import zlib
from typing import Callable

import numpy as np
from numpy.typing import NDArray

from ..core.layout import random_positions
from ..core.params import SystemParams
from .disasters import apply_disaster
from .types import Task, TaskSpec, check_split

__all__ = ["PLACEMENTS", "generate_layout", "generate_task", "stream_key", "task_rngs", "uniform_placement"]

PlacementFn = Callable[[int, SystemParams, np.random.Generator], NDArray[np.float64]]


def uniform_placement(n_sensors: int, params: SystemParams, rng: np.random.Generator) -> NDArray[np.float64]:
    """The paper's placement: N sensors independently uniform over [0, L]^2."""
    return random_positions(n_sensors, params, rng)


#: Layout generators a family file may name in its `placement` field.
PLACEMENTS: dict[str, PlacementFn] = {"uniform": uniform_placement}


def stream_key(stream: str) -> int:
    """Stable 32-bit key of a stream name: zlib.crc32 of its UTF-8 bytes."""
    return zlib.crc32(stream.encode("utf-8"))


def task_rngs(stream: str, seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """(layout_rng, disaster_rng) of the task with this stream and seed."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    root = np.random.SeedSequence([stream_key(stream), int(seed)])
    layout_ss, disaster_ss = root.spawn(2)
    return np.random.Generator(np.random.PCG64(layout_ss)), np.random.Generator(np.random.PCG64(disaster_ss))


def generate_layout(
    placement: str, n_sensors: int, params: SystemParams, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Draw a pre-disaster layout with the named placement."""
    if placement not in PLACEMENTS:
        raise ValueError(f"unknown placement {placement!r} (known: {', '.join(PLACEMENTS)})")
    return PLACEMENTS[placement](n_sensors, params, rng)


def generate_task(spec: TaskSpec, split: str = "test", index: int = 0) -> Task:
    """Task `index` of `split` ("train" or "test") of the variant `spec`, deterministically."""
    check_split(split)
    try:
        seed = spec.seeds(split).seed(index)
    except ValueError as exc:
        raise ValueError(f"{spec.task_id} split {split!r}: {exc}") from None
    layout_rng, disaster_rng = task_rngs(spec.stream, seed)
    before = generate_layout(spec.placement, spec.n_sensors, spec.params, layout_rng)
    after, moved = apply_disaster(spec.disaster, before, spec.params, disaster_rng)
    return Task(
        task_id=spec.task_id,
        family=spec.family,
        variant=spec.variant,
        split=split,
        index=int(index),
        params=spec.params,
        n_uavs=spec.n_uavs,
        before=before,
        after=after,
        moved=moved,
        disaster=spec.disaster.model,
        seed=seed,
        information=spec.information,
    )
