"""Typed records of the task catalogue: seed ranges, disaster and variant specs, and the Task.

A *variant* (`TaskSpec`) is one registered id such as `uavbench/density-n120-v0`: the
distribution of instances. A `Task` is one instance of it, drawn deterministically from
`(variant, split, index)`: a pre-disaster layout, the post-disaster layout and what moved.
"""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.belief import check_information
from ..core.grid import validate_positions
from ..core.params import SystemParams

__all__ = ["SPLITS", "PHASES", "HASH_DECIMALS", "SeedRange", "DisasterSpec", "TaskSpec", "Task", "layout_sha256"]

#: The two splits every variant hands out. Test seeds never overlap train seeds.
SPLITS: tuple[str, ...] = ("train", "test")
#: The two phases of a task: the layout before the disaster and the one after it.
PHASES: tuple[str, ...] = ("before", "after")
#: Layouts are rounded to this many decimals of a metre (micrometres) before hashing, so that
#: a last-bit difference in floating point never changes a hash.
HASH_DECIMALS: int = 6


def check_split(split: str) -> str:
    """Return `split` if it is "train" or "test", else raise a ValueError saying so."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    return split


def layout_sha256(positions: NDArray[np.float64]) -> str:
    """sha256 hex digest of the float64 little-endian bytes of `positions` rounded to micrometres.

    `+ 0.0` turns a rounded -0.0 into +0.0 so the two never hash differently.
    """
    rounded = np.round(np.asarray(positions, dtype=np.float64), HASH_DECIMALS) + 0.0
    return hashlib.sha256(np.ascontiguousarray(rounded, dtype="<f8").tobytes()).hexdigest()


@dataclass(frozen=True)
class SeedRange:
    """The seeds `start, start + 1, ..., start + count - 1`; index i of a split uses seed start + i."""

    start: int
    count: int

    def __post_init__(self) -> None:
        for name in ("start", "count"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise TypeError(f"SeedRange.{name} must be an int, got {type(value).__name__} {value!r}")
        if self.start < 0 or self.count < 1 or self.stop > 2**63:
            raise ValueError(f"SeedRange needs start >= 0, count >= 1, start + count <= 2**63; got {self}")

    @property
    def stop(self) -> int:
        """One past the last seed."""
        return self.start + self.count

    def overlaps(self, other: "SeedRange") -> bool:
        return self.start < other.stop and other.start < self.stop

    def seed(self, index: int) -> int:
        """The seed of task `index`; a ValueError naming the valid range when out of range."""
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise TypeError(f"index must be an int, got {type(index).__name__} {index!r}")
        if not 0 <= index < self.count:
            raise ValueError(f"index {index} is out of range: valid indices are 0..{self.count - 1}")
        return self.start + int(index)


@dataclass(frozen=True)
class DisasterSpec:
    """Which disaster model moves the sensors, and its parameters (see disasters.py)."""

    model: str
    """Name of the model: "landslide", "earthquake" or "none"."""
    fraction_moved: float
    """Fraction of the N sensors the disaster moves, in [0, 1]."""
    displacement_m: float
    """Characteristic displacement of a moved sensor, metres."""
    options: tuple[tuple[str, float], ...] = ()
    """Model-specific parameters (sorted name/value pairs), e.g. ("spread", 0.5)."""

    def describe(self) -> str:
        if self.model == "none":
            return "none"
        extra = "".join(f", {k}={v:g}" for k, v in self.options)
        return f"{self.model} {self.fraction_moved:.0%} {self.displacement_m:g} m{extra}"


@dataclass(frozen=True)
class TaskSpec:
    """One registered variant: everything needed to generate its tasks, read from a family file."""

    task_id: str
    """Registered id, e.g. "uavbench/density-n120-v0"."""
    family: str
    variant: str
    version: int
    """Bumped by any change that can change a score; part of the id."""
    description: str
    n_sensors: int
    cells_per_side: int
    cell_side_m: float
    n_uavs: int
    placement: str
    """Layout generator name; "uniform" is the paper's uniform random placement."""
    disaster: DisasterSpec
    params: SystemParams
    """System parameters: Table I with L = cells_per_side * cell_side_m and the overrides below."""
    param_overrides: tuple[tuple[str, float], ...]
    """SystemParams fields the family file overrides (sorted name/value pairs)."""
    train_seeds: SeedRange
    test_seeds: SeedRange
    stream: str
    """Name keying the random stream; variants sharing a stream share layouts for equal seeds."""
    source: str = ""
    """The family file the variant was read from (for messages only)."""
    information: str = "full"
    """What a non-privileged agent is told of the layout: "full" (v0: the map it flies) or "discover"
    (v1: the pre-disaster deployment map, corrected only where its UAVs sense; docs/model.md)."""

    def __post_init__(self) -> None:
        check_information(self.information)

    def seeds(self, split: str) -> SeedRange:
        return self.train_seeds if check_split(split) == "train" else self.test_seeds

    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON-ready description of the variant (what `task_spec` users print)."""
        out = asdict(self)
        out["disaster"]["options"] = dict(self.disaster.options)
        out["param_overrides"] = dict(self.param_overrides)
        out["params"] = self.params.to_dict()
        if out["information"] == "full":  # the v0 default: absent, so that v0 specs hash as they always did
            del out["information"]
        return out

    def score_relevant_dict(self) -> dict[str, Any]:
        """`to_dict()` without the fields that cannot change a score (description, source)."""
        out = self.to_dict()
        del out["description"], out["source"]
        return out


@dataclass(frozen=True, eq=False)
class Task:
    """One task instance: a pre-disaster and a post-disaster sensor layout of one variant.

    Arrays are read-only copies. `moved` holds the ascending indices of the sensors the
    disaster moved; every other sensor has `after[i] == before[i]`.
    """

    task_id: str
    family: str
    variant: str
    split: str
    """ "train" or "test"."""
    index: int
    """Index within the split, 0 <= index < n_tasks(task_id, split)."""
    params: SystemParams
    n_uavs: int
    before: NDArray[np.float64]   # (N, 2) metres, pre-disaster layout
    after: NDArray[np.float64]    # (N, 2) metres, post-disaster layout
    moved: NDArray[np.int64]      # (M,) ascending indices of the sensors the disaster moved
    disaster: str
    """Name of the disaster model ("landslide", "earthquake", "none")."""
    seed: int
    """The seed (from the split's seed range) the generator used."""
    information: str = "full"
    """The variant's information model: "full" (v0) or "discover" (v1: an agent is given `before` as
    its map and learns `after` only by sensing; `dataclasses.replace(task, after=...)` keeps it)."""

    def __post_init__(self) -> None:
        check_split(self.split)
        check_information(self.information)
        before = validate_positions(self.before, self.params, name="Task.before").copy()
        after = validate_positions(self.after, self.params, name="Task.after").copy()
        if before.shape != after.shape:
            raise ValueError(f"Task.before {before.shape} and Task.after {after.shape} differ in shape")
        moved = np.asarray(self.moved, dtype=np.int64).reshape(-1).copy()
        if moved.size and (moved.min() < 0 or moved.max() >= before.shape[0] or np.any(np.diff(moved) <= 0)):
            raise ValueError("Task.moved must hold ascending, distinct sensor indices in [0, N)")
        if isinstance(self.n_uavs, bool) or not isinstance(self.n_uavs, int) or self.n_uavs < 1:
            raise ValueError(f"Task.n_uavs must be an int >= 1, got {self.n_uavs!r}")
        for name, arr in (("before", before), ("after", after), ("moved", moved)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def n_sensors(self) -> int:
        return int(self.before.shape[0])

    def layout(self, phase: str) -> NDArray[np.float64]:
        """The (N, 2) layout of `phase`: "before" or "after" the disaster."""
        if phase == "before":
            return self.before
        if phase == "after":
            return self.after
        raise ValueError(f"phase must be one of {PHASES}, got {phase!r}")

    @property
    def agent_layout(self) -> NDArray[np.float64]:
        """The post-disaster map as an agent is given it: `after` under full information, the deployment
        map `before` under the "discover" model (the agent learns `after` only by flying)."""
        return self.after if self.information == "full" else self.before

    def layout_hash(self, phase: str) -> str:
        """sha256 hex of the float64 little-endian bytes of the layout rounded to micrometres."""
        return layout_sha256(self.layout(phase))

    def __repr__(self) -> str:
        return (
            f"Task({self.task_id!r}, split={self.split!r}, index={self.index}, seed={self.seed}, "
            f"N={self.n_sensors}, C={self.params.cells_per_side}, K={self.n_uavs}, "
            f"disaster={self.disaster!r}, moved={self.moved.size}, information={self.information!r})"
        )
