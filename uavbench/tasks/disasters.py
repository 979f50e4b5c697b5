"""Disaster models: how a landslide or an earthquake moves sensors of a layout.

Every model is a function `model(positions, params, rng, *, fraction_moved, displacement_m,
**options) -> (after, moved)`: `positions` is the (N, 2) pre-disaster layout in metres,
`after` the post-disaster layout and `moved` the ascending indices of the sensors it moved.

Common parameters
- `fraction_moved` in [0, 1]: the disaster moves `k = round(fraction_moved * N)` sensors
  (halves round up; at least one when the fraction is positive).
- `displacement_m` >= 0: the characteristic distance a moved sensor travels, metres.

Boundary rule: a sensor pushed past an edge of the area [0, L]^2 is *reflected* back into it
(it bounces off the edge like a billiard ball, folding as many times as needed), so moved
sensors never pile up on the boundary as clipping would make them do. The travelled distance
of a reflected sensor is therefore shorter than its drawn displacement.

Determinism: the models use only the generator's uniform doubles and integers plus
correctly rounded arithmetic (+, *, /, sqrt; no sin/cos/exp, whose last bit may differ between
platforms), so a given generator state gives bit-identical layouts everywhere.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
from numpy.typing import NDArray

from ..core.params import SystemParams
from .types import DisasterSpec

__all__ = [
    "DisasterModel",
    "DISASTERS",
    "apply_disaster",
    "disaster_model",
    "earthquake",
    "landslide",
    "no_disaster",
    "n_moved",
    "reflect_into",
]

DisasterFn = Callable[..., tuple[NDArray[np.float64], NDArray[np.int64]]]


def n_moved(fraction_moved: float, n_sensors: int) -> int:
    """k = round(fraction * N), halves rounding up, and at least 1 when the fraction is > 0."""
    if not 0.0 <= fraction_moved <= 1.0:
        raise ValueError(f"fraction_moved must be in [0, 1], got {fraction_moved!r}")
    k = int(math.floor(fraction_moved * n_sensors + 0.5))
    return min(n_sensors, max(k, 1)) if fraction_moved > 0 else 0


def reflect_into(values: NDArray[np.float64], side: float) -> NDArray[np.float64]:
    """Fold coordinates into [0, side] by reflection at both edges (any number of times)."""
    folded = np.mod(values, 2.0 * side)
    return np.where(folded > side, 2.0 * side - folded, folded)


def _uniform_in_disc(n: int, rng: np.random.Generator, *, min_radius2: float = 0.0) -> NDArray[np.float64]:
    """n points uniform in the unit disc, by rejection from the square (arithmetic only)."""
    out = np.empty((0, 2))
    while out.shape[0] < n:
        pts = rng.random((max(2 * (n - out.shape[0]), 16), 2)) * 2.0 - 1.0
        r2 = (pts * pts).sum(axis=1)
        out = np.vstack([out, pts[(r2 <= 1.0) & (r2 > min_radius2)]])
    return out[:n]


def _random_directions(n: int, rng: np.random.Generator) -> NDArray[np.float64]:
    """n unit vectors with uniformly distributed directions."""
    pts = _uniform_in_disc(n, rng, min_radius2=1e-12)
    return pts / np.sqrt((pts * pts).sum(axis=1))[:, None]


def _magnitudes(n: int, displacement_m: float, spread: float, rng: np.random.Generator) -> NDArray[np.float64]:
    """n distances uniform in [(1 - spread) d, (1 + spread) d]."""
    return displacement_m * (1.0 + spread * (2.0 * rng.random(n) - 1.0))


def landslide(
    positions: NDArray[np.float64],
    params: SystemParams,
    rng: np.random.Generator,
    *,
    fraction_moved: float,
    displacement_m: float,
    spread: float = 0.25,
    jitter_fraction: float = 0.1,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A contiguous group of sensors slides together.

    An epicentre is drawn uniformly in the area; its k nearest sensors move by one common
    displacement: a uniformly random direction and a length uniform in
    [(1 - spread) d, (1 + spread) d], d = `displacement_m`. Each moved sensor adds its own
    jitter, uniform in a disc of radius `jitter_fraction * d`.
    """
    pos = np.asarray(positions, dtype=np.float64)
    k = n_moved(fraction_moved, pos.shape[0])
    after = pos.copy()
    if k == 0:
        return after, np.zeros(0, dtype=np.int64)
    epicentre = rng.random(2) * params.area_side_m
    d2 = ((pos - epicentre) ** 2).sum(axis=1)
    moved = np.sort(np.argsort(d2, kind="stable")[:k]).astype(np.int64)
    shift = _random_directions(1, rng)[0] * _magnitudes(1, displacement_m, spread, rng)[0]
    jitter = _uniform_in_disc(k, rng) * (jitter_fraction * displacement_m)
    after[moved] = reflect_into(pos[moved] + shift + jitter, params.area_side_m)
    return after, moved


def earthquake(
    positions: NDArray[np.float64],
    params: SystemParams,
    rng: np.random.Generator,
    *,
    fraction_moved: float,
    displacement_m: float,
    spread: float = 0.5,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Sensors scattered independently.

    k sensors chosen uniformly at random without replacement each move in their own uniformly
    random direction by a length uniform in [(1 - spread) d, (1 + spread) d].
    """
    pos = np.asarray(positions, dtype=np.float64)
    n = pos.shape[0]
    k = n_moved(fraction_moved, n)
    after = pos.copy()
    if k == 0:
        return after, np.zeros(0, dtype=np.int64)
    moved = np.sort(rng.permutation(n)[:k]).astype(np.int64)
    shift = _random_directions(k, rng) * _magnitudes(k, displacement_m, spread, rng)[:, None]
    after[moved] = reflect_into(pos[moved] + shift, params.area_side_m)
    return after, moved


def no_disaster(
    positions: NDArray[np.float64],
    params: SystemParams,
    rng: np.random.Generator,
    *,
    fraction_moved: float = 0.0,
    displacement_m: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Nothing moves: the post-disaster layout equals the pre-disaster one."""
    return np.array(positions, dtype=np.float64), np.zeros(0, dtype=np.int64)


@dataclass(frozen=True)
class DisasterModel:
    """A registered disaster model and the defaults of its model-specific options."""

    name: str
    apply: DisasterFn
    options: Mapping[str, float]
    """Option name -> default value; any other option is an error."""
    option_bounds: Mapping[str, tuple[float, float]]
    """Option name -> inclusive (low, high) range."""


DISASTERS: dict[str, DisasterModel] = {
    "landslide": DisasterModel(
        "landslide", landslide, {"spread": 0.25, "jitter_fraction": 0.1},
        {"spread": (0.0, 1.0), "jitter_fraction": (0.0, 1.0)},
    ),
    "earthquake": DisasterModel("earthquake", earthquake, {"spread": 0.5}, {"spread": (0.0, 1.0)}),
    "none": DisasterModel("none", no_disaster, {}, {}),
}


def disaster_model(name: str) -> DisasterModel:
    """The model called `name`; a ValueError with close matches otherwise."""
    if name not in DISASTERS:
        close = difflib.get_close_matches(str(name), DISASTERS, n=2)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ValueError(f"unknown disaster model {name!r}{hint} (known: {', '.join(DISASTERS)})")
    return DISASTERS[name]


def apply_disaster(
    spec: DisasterSpec, positions: NDArray[np.float64], params: SystemParams, rng: np.random.Generator
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """Apply the disaster `spec` to `positions`; returns (after, moved)."""
    model = disaster_model(spec.model)
    options = dict(model.options)
    options.update(dict(spec.options))
    return model.apply(
        positions, params, rng, fraction_moved=spec.fraction_moved, displacement_m=spec.displacement_m, **options
    )
